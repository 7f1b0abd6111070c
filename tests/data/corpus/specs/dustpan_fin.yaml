# dustpan_gltf.yaml on ../damaged/dustpan_fin.gltf: a stray triangle on an edge of the floor
# (three triangles on that edge); its face labels file has a line for it.
class: dustpan
name: corpus_dustpan_fin
mesh: ../damaged/dustpan_fin.gltf
up_axis: y
keypoints:
  handle_start: [-0.1691, 0.0600, 0.0000]
  handle_end: [-0.0491, 0.0450, 0.0000]
parts:
  default: pan
  labels: {file: ../damaged/dustpan_fin_face_labels.txt, per: face}
mass_kg: 0.246
com: [0.0063, 0.0182, 0.0000]
friction: 0.4
collision: pieces
collision_mesh: ../../../../plugins/objects/specs/dustpan_collision.obj
