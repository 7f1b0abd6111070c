# A table spoon as an OBJ in centimetres, turned 60 degrees; its groups ('g handle',
# 'g bowl') are the parts. The collision model is one convex piece per object of
# spoon_collision.obj (collision: pieces), in the same units and frame as the mesh.
class: spoon
mesh: spoon.obj
units: cm
keypoints:
  handle_start: [-4.572, -7.919, 0.098]
  handle_end: [1.678, 2.906, 0.806]
  tip: [4.528, 7.842, 0.850]
parts:
  default: handle
  groups: {handle: handle, bowl: bowl}
mass_kg: 0.053
friction: 0.35
collision: pieces
collision_mesh: spoon_collision.obj
