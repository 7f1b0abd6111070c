# A mug as a GLB (glTF binary), metres, Y up as glTF files are. Each glaze is a material;
# the materials are the parts (node or mesh names would do as well).
class: cup
name: mug_glb
mesh: cup.glb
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
collision_mesh: cup_collision.obj
