format: taskgrasp-exemplar
version: 1
class: hammer
task: tool_use
keypoints:
  handle_start:
  - 0.4454109928943185
  - 0.14064611020576018
  - 0.02149096290449582
  handle_end:
  - 0.48139103381273624
  - -0.15718507744341742
  - 0.022912342160490547
  face:
  - 0.5328058224727897
  - -0.16607553571042566
  - 0.024486908400639322
links:
- - handle_start
  - handle_end
- - handle_end
  - face
parts:
- handle
source:
  instance: canonical_0
  object: hammer
  seed: 0
  cloud: sim
  sim: mujoco
cloud: hammer__tool_use.npz
