# The default trial: a screwdriver on the tray, handed over, seen by 4 cameras, fused with
# the paper's probabilistic SDF (fusion=tsdf is Open3D's TSDF, the swappable baseline;
# docs/fusion.md), keypoints detected in the colour images by the stacked hourglass and
# triangulated (keypoints=oracle reads the simulator's ground truth instead, for ablations;
# docs/keypoints.md), the task model of the class and task (P1 + P2 + P3), executed in the
# simulator that rendered it.
# `gripper` and `sim` are not in this list on purpose: the console script adds
# +gripper=panda and +sim=mujoco when the command line chooses none (see docs/config.md).
defaults:
  - taskgrasp_schema
  - executor: simulator
  - fusion: psdf
  - keypoints: hourglass
  - constraints: task_model
  - sampling: seeds
  - object: screwdriver
  - task: handover
  # After executor and keypoints: source=capture overrides both (conf/source/capture.yaml).
  - source: simulator
  - _self_

seed: 0
# true: a job whose folder already holds a complete, valid result.json for the same config is
# skipped (rerun a killed sweep with the same overrides and hydra.sweep.dir; docs/sweeps.md).
resume: false

hydra:
  job:
    name: taskgrasp
    chdir: false
  help:
    app_name: taskgrasp
  callbacks:
    # A sweep's progress bar (done, failed, skipped, trials/min, time left) and its summary.
    taskgrasp_sweep:
      _target_: taskgrasp_core.sweep.SweepCallback
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${object.name}_${task.name}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${object.name}_${task.name}_s${seed}
