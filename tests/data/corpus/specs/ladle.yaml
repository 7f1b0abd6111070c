# A stainless soup ladle, binary STL in millimetres (tools/make_corpus.py ladle()): a
# hemispherical bowl (outer radius 45, wall 2.5, centre (0, 0, 45)) and a 16 x 4 mm strip
# handle rising at 25 degrees toward -x for 250 mm, a 4 mm hanging hole 14 mm from its end.
# Keypoints on the handle's centre line (p0 = (-43.75, 0, 43), u = (-0.9063, 0, 0.4226)).
class: spoon
name: corpus_ladle
mesh: ../modelled/ladle.stl
pose_offset: auto   # rests on its bowl and the handle's end, as the frame helper finds
units: mm
keypoints:
  handle_start: [-268.52, 0.0, 147.81]  # butt: p0 + 248 u, past the hole
  handle_end: [-45.56, 0.0, 43.85]      # neck: where the handle leaves the bowl's rim
  tip: [43.75, 0.0, 44.0]               # far end of the bowl, in the rim
parts:
  default: handle
  regions:
    - {part: bowl, sphere: {center: [0.0, 0.0, 45.0], radius: 45.5}}
mass_kg: 0.22
friction: 0.35
collision: slices
slices: 12
