# A dustpan as a GLTF with its buffers embedded, metres, Y up. Parts come from a per-face
# label file (one part name per triangle, file order); the centre of mass was measured
# (balanced on an edge) and is given explicitly, in the mesh frame.
class: dustpan
mesh: dustpan.gltf
up_axis: y
keypoints:
  handle_start: [-0.1691, 0.0600, 0.0000]
  handle_end: [-0.0491, 0.0450, 0.0000]
parts:
  default: pan
  labels: {file: dustpan_face_labels.txt, per: face}
mass_kg: 0.246
com: [0.0063, 0.0182, 0.0000]
friction: 0.4
collision: pieces
collision_mesh: dustpan_collision.obj
