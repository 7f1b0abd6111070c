# hammer_scan.yaml on the damaged copy ../damaged/hammer_open_rims.stl: a hole in the handle
# whose rim touches itself, and a flap on an edge beside it (tools/make_corpus.py).
class: hammer
name: corpus_hammer_open_rims
mesh: ../damaged/hammer_open_rims.stl
units: mm
keypoints:
  handle_start: [-21.22, -125.97, 11.54]
  handle_end: [224.53, 46.08, 12.98]
  face: [208.15, 95.62, 14.55]
parts:
  default: handle
  regions:
    - part: handle              # mm along the handle from the butt
      slab:
        origin: &butt [-21.22, -125.97, 11.54]
        direction: &along [0.8192, 0.5736, 0.0000]
        intervals: [[-5, 299]]
    - part: head
      slab: {origin: *butt, direction: *along, intervals: [[299, 340]]}
    - part: face                # mm across the handle, toward the face
      slab:
        origin: *butt
        direction: &across [-0.5736, 0.8192, 0.0000]
        intervals: [[44, 60]]
    - part: claw
      slab: {origin: *butt, direction: *across, intervals: [[-80, -19]]}
part_density_kg_m3: {handle: 700, head: 7850, face: 7850, claw: 7850}  # ash, steel
friction: 0.5
collision: slices
slices: 12
