# A polypropylene dustpan, OBJ in metres (tools/make_corpus.py dustpan()): a 2.5 mm floor
# (x 0 to 0.22, y -0.125 to 0.125), a back wall 80 mm tall at x = 0, sloping side walls, a
# lip at the front, and a tube handle (radius 12 mm) from the back wall toward -x at z = 0.05.
class: dustpan
name: corpus_dustpan
mesh: ../modelled/dustpan.obj
keypoints:
  handle_start: [-0.150, 0.0, 0.050]  # butt, centre of the handle's end face
  handle_end: [0.0, 0.0, 0.050]       # where the handle meets the back wall
parts:
  default: pan
  regions:
    - {part: handle, box: {min: [-0.2, -0.05, 0.0], max: [-0.0005, 0.05, 0.1]}}
    - {part: lip, box: {min: [0.214, -0.13, -0.01], max: [0.24, 0.13, 0.01]}}
density_kg_m3: 905
friction: 0.4
collision: decompose
vhacd: {resolution: 100000}
