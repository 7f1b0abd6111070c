# spoon_obj.yaml on ../damaged/spoon_duplicated.obj: every 5th triangle listed twice, 40 once
# more the other way round; the groups still label the parts (face_source).
class: spoon
name: corpus_spoon_duplicated
mesh: ../damaged/spoon_duplicated.obj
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
collision_mesh: ../../../../plugins/objects/specs/spoon_collision.obj
