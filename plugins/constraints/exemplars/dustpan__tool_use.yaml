format: taskgrasp-exemplar
version: 1
class: dustpan
task: tool_use
keypoints:
  handle_start:
  - 0.44538050547716806
  - 0.1310664283805521
  - 0.12290372703094138
  handle_end:
  - 0.45984540306135696
  - 0.016323435356057778
  - 0.08755104269637118
links:
- - handle_start
  - handle_end
parts:
- handle
source:
  instance: canonical_0
  object: dustpan
  seed: 0
  cloud: sim
  sim: mujoco
cloud: dustpan__tool_use.npz
