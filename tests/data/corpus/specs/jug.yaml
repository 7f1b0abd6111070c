# A 1 l stoneware jug, binary PLY in metres (tools/make_corpus.py jug()): a body of
# revolution about z (base radius 62 mm, 200 mm tall, 4 mm wall) and a C handle on +x, a
# tube of radius 9 mm on a circle of radius 60 mm about (0.040, 0, 0.110).
class: cup
name: corpus_jug
mesh: ../modelled/jug.ply
keypoints:
  top: [0.0, 0.0, 0.200]      # centre of the opening, at rim height (off the material)
  bottom: [0.0, 0.0, 0.0]     # centre of the base
  handle: [0.100, 0.0, 0.110] # outermost point of the handle's centre line
parts:
  default: body
  regions:
    - {part: rim, box: {min: [-0.07, -0.07, 0.190], max: [0.07, 0.07, 0.21]}}
    - {part: cup_handle, box: {min: [0.0625, -0.02, 0.03], max: [0.12, 0.02, 0.19]}}
density_kg_m3: 2400
friction: 0.5
collision: decompose
vhacd: {resolution: 100000}
