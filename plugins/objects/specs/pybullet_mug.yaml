# The mug shipped with pybullet_data (objects/mug.obj, z up, metres; handle toward +y).
# mug.obj is the hollow render mesh (24 open edges at the handle joints; the loader closes
# them). mug_col.obj is a solid cylinder plus handle (no cavity), so the collision model is a
# V-HACD decomposition of the hollow render mesh instead.
class: cup
name: pybullet_mug
mesh: pybullet_data://objects/mug.obj
collision: decompose
scale: 1.0
pose_offset: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
keypoints:
  top: [0.0, 0.0, 0.100]      # centre of the opening, on the axis at rim height
  bottom: [0.0, 0.0, 0.0]     # centre of the base
  handle: [0.0, 0.075, 0.050] # middle of the handle's outer side
parts:
  default: body
  regions:
    - {part: rim, box: {min: [-0.05, -0.05, 0.090], max: [0.05, 0.05, 0.11]}}
    - {part: cup_handle, box: {min: [-0.02, 0.0415, 0.0], max: [0.02, 0.10, 0.1]}}
mass_kg: 0.30
friction: 0.5
