# A rubber mallet, OBJ in centimetres with groups 'handle' and 'head' (tools/make_corpus.py
# mallet()): a wooden handle (radius 1.3) along x from the butt at x = 0 into a rubber head
# (radius 3.2, 10 long along y) centred at (30, 0, 3.2). The +y end of the head strikes.
class: hammer
name: corpus_mallet
mesh: ../modelled/mallet.obj
pose_offset: auto   # rests on its head and the butt
units: cm
keypoints:
  handle_start: [0.0, 0.0, 3.2]   # butt, centre of the end face
  handle_end: [26.8, 0.0, 3.2]    # where the handle enters the head
  face: [30.0, 5.0, 3.2]          # centre of the striking face
parts:
  default: handle
  groups: {head: head}
  regions:
    - {part: face, slab: {origin: [30.0, 0.0, 3.2], direction: [0, 1, 0], intervals: [[4.9, 5.1]]}}
part_density_kg_m3: {handle: 700, head: 1100, face: 1100}  # ash, rubber
friction: 0.6
collision: slices
slices: 12
