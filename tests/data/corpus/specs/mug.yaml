# pybullet_data's objects/mug.obj (copied to ../pybullet/mug.obj), z up, metres, handle
# toward +y: the shipped pybullet_mug.yaml on the corpus copy. 24 open edges where the handle
# joins the body; the handle is a second body sunk into the wall (the repair unites them).
class: cup
name: corpus_mug
mesh: ../pybullet/mug.obj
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
collision: decompose
vhacd: {resolution: 100000}
