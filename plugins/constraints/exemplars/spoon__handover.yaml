format: taskgrasp-exemplar
version: 1
class: spoon
task: handover
keypoints:
  handle_start:
  - 0.4587347024587853
  - 0.061128386942666806
  - 0.010919633894428278
  handle_end:
  - 0.47423505259080184
  - -0.06290490246181642
  - 0.01802010359397127
  tip:
  - 0.481303249023154
  - -0.11946484321007506
  - 0.01846919871438766
links:
- - handle_start
  - handle_end
- - handle_end
  - tip
parts:
- bowl
source:
  instance: canonical_0
  object: spoon
  seed: 0
  cloud: sim
  sim: mujoco
cloud: spoon__handover.npz
