# A user's STL scan of a 330 mm claw hammer (binary STL, millimetres), lying diagonally on the
# scanner table at 35 degrees. Parts are slabs measured along the handle from the butt, and
# across it for the face and the claw; the wooden handle and the steel head have their own
# densities, so the centre of mass sits near the head as in the real tool.
class: hammer
name: claw_hammer_scan
mesh: hammer_scan.stl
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
# V-HACD (collision: decompose) cuts this hammer into 4 hulls 31 % larger than the solid;
# 12 exact slabs along the handle give 15 pieces 7 % larger, as the generator's are.
collision: slices
slices: 12
