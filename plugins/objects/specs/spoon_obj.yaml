# A table spoon as an OBJ in centimetres, turned 60 degrees; its groups ('g handle',
# 'g bowl') are the parts. The collision model is one convex piece per object of
# spoon_collision.obj (collision: pieces), in the same units and frame as the mesh.
class: spoon
mesh: spoon.obj
units: cm
keypoints:
  handle_start: [-4.574, -7.923, 0.124]
  handle_end: [1.676, 2.902, 0.815]
  tip: [4.513, 7.817, 0.850]
parts:
  default: handle
  groups: {handle: handle, bowl: bowl}
mass_kg: 0.065
friction: 0.35
collision: pieces
collision_mesh: spoon_collision.obj
