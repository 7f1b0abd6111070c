# screwdriver_ply.yaml on ../damaged/screwdriver_debris.ply: three floating specks (two
# closed, one an open cap); its vertex labels file has a line for each of their vertices.
class: screwdriver
name: corpus_screwdriver_debris
mesh: ../damaged/screwdriver_debris.ply
pose_offset: auto
keypoints:
  handle_start: [0.15543, 0.11827, 0.38906]
  handle_end: [0.20375, 0.09062, 0.30599]
  tip: [0.25207, 0.06296, 0.22292]
parts:
  default: handle
  labels: {file: ../damaged/screwdriver_debris_vertex_labels.txt, per: vertex}
part_density_kg_m3: {handle: 1200, shaft: 7850, tip: 7850}
friction: 0.45
collision: pieces
collision_mesh: ../../../../plugins/objects/specs/screwdriver_collision.obj
