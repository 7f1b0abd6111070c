# cup_glb.yaml on ../damaged/cup_inside_out.glb: every triangle wound inward.
class: cup
name: corpus_cup_inside_out
mesh: ../damaged/cup_inside_out.glb
up_axis: y
keypoints:
  top: [0.0000, 0.0950, 0.0000]
  bottom: [0.0000, 0.0000, 0.0000]
  handle: [0.0690, 0.0508, 0.0000]
parts:
  default: body
  groups: {rim_glaze: rim, handle_glaze: cup_handle}
mass_kg: 0.369
friction: 0.5
collision: pieces
collision_mesh: ../../../../plugins/objects/specs/cup_collision.obj
