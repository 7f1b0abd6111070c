# A screwdriver as a binary PLY in metres, tumbled in space as a scanner might leave it.
# pose_offset: auto turns it into the class's object frame (resting face down, the handle
# axis along x from handle_start toward handle_end). Parts come from a per-vertex label
# file (one part name per vertex, file order). Plastic handle, steel shaft and tip.
class: screwdriver
mesh: screwdriver.ply
pose_offset: auto
keypoints:
  handle_start: [0.15543, 0.11827, 0.38906]
  handle_end: [0.20375, 0.09062, 0.30599]
  tip: [0.25207, 0.06296, 0.22292]
parts:
  default: handle
  labels: {file: screwdriver_vertex_labels.txt, per: vertex}
part_density_kg_m3: {handle: 1200, shaft: 7850, tip: 7850}
friction: 0.45
collision: pieces
collision_mesh: screwdriver_collision.obj
