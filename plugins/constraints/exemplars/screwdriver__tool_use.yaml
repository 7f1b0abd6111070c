format: taskgrasp-exemplar
version: 1
class: screwdriver
task: tool_use
keypoints:
  handle_start:
  - 0.4647780943392599
  - 0.06914068785892759
  - 0.03085903655048771
  handle_end:
  - 0.47712571681855187
  - -0.029665504099786237
  - 0.02164640122031843
  tip:
  - 0.4894733392978438
  - -0.12847169605850006
  - 0.012433765890149147
links:
- - handle_start
  - handle_end
- - handle_end
  - tip
parts:
- handle
source:
  instance: canonical_0
  object: screwdriver
  seed: 0
  cloud: sim
  sim: mujoco
cloud: screwdriver__tool_use.npz
