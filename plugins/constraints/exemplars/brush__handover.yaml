format: taskgrasp-exemplar
version: 1
class: brush
task: handover
keypoints:
  handle_start:
  - 0.4509814796613581
  - 0.10508413926435445
  - 0.06374034938400337
  handle_end:
  - 0.4683428977243072
  - -0.03384265483542201
  - 0.05385201680087057
links:
- - handle_start
  - handle_end
parts:
- block
source:
  instance: canonical_0
  object: brush
  seed: 0
  cloud: sim
  sim: mujoco
cloud: brush__handover.npz
