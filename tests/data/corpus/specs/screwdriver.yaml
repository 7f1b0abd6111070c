# A flat-blade screwdriver, ASCII STL in millimetres (tools/make_corpus.py screwdriver()):
# along +x on the axis (x, 0, 14): a fluted handle to x = 100, a 3 mm shaft to x = 220, a
# flat blade to x = 230.
class: screwdriver
name: corpus_screwdriver
mesh: ../modelled/screwdriver.stl
pose_offset: auto   # rests on two flats of its fluted handle and the blade
units: mm
keypoints:
  handle_start: [0.0, 0.0, 14.0]    # butt, centre of the end face
  handle_end: [100.0, 0.0, 14.0]    # where the shaft leaves the handle
  tip: [230.0, 0.0, 14.0]           # end of the blade
parts:
  default: handle
  regions:
    - {part: shaft, slab: {origin: [0, 0, 14], direction: [1, 0, 0], intervals: [[100.5, 220]]}}
    - {part: tip, slab: {origin: [0, 0, 14], direction: [1, 0, 0], intervals: [[220, 231]]}}
part_density_kg_m3: {handle: 1200, shaft: 7850, tip: 7850}
friction: 0.45
collision: slices
slices: 12
