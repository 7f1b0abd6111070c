format: taskgrasp-exemplar
version: 1
class: cup
task: handover
keypoints:
  top:
  - 0.47245876545114696
  - -0.013464730090862473
  - 0.10499563087679015
  bottom:
  - 0.4724584132074
  - -0.013463407345930961
  - 0.009995630886651813
  handle:
  - 0.4810148481029457
  - -0.08193155724652376
  - 0.06081964584088631
links:
- - top
  - bottom
- - top
  - handle
- - bottom
  - handle
parts:
- body
source:
  instance: canonical_0
  object: cup
  seed: 0
  cloud: sim
  sim: mujoco
cloud: cup__handover.npz
