# A scrub brush, GLB in metres, Y up (tools/make_corpus.py scrub_brush()): a wooden block
# (160 x 60 x 20 mm), 24 nylon tufts sunk into its underside and a round handle (radius
# 11 mm) rising 10 degrees from the block's -x end for 130 mm; one node per part.
class: brush
name: corpus_scrub_brush
mesh: ../modelled/scrub_brush.glb
up_axis: y
keypoints:
  handle_start: [-0.19803, 0.05257, 0.0]  # butt, centre of the handle's end face
  handle_end: [-0.0800, 0.03176, 0.0]     # where the handle's axis meets the block
parts:
  default: handle
  groups: {block: block, bristles: bristles}
part_density_kg_m3: {handle: 700, block: 700, bristles: 450}
friction: 0.55
collision: slices
slices: 10
