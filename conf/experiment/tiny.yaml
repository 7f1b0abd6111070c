# @package _global_
# The smallest trial that still runs every stage, for testing sweeps, launchers and resume
# (seconds of compute, not the paper's protocol: a 0.5 s hold, 8 seeds, no refinement, small
# images, a 4 mm fusion grid, the baseline criteria, ground-truth keypoints: no network to
# load). E.g.:
#   taskgrasp -m +experiment=tiny seed=0,1,2,3 hydra/launcher=joblib hydra.launcher.n_jobs=2
defaults:
  - override /constraints: baseline
  - override /keypoints: oracle
cameras:
  width_px: 240
  height_px: 135
fusion:
  voxel_size_m: 0.004
sampling:
  n_seeds: 8
  refine_iterations: 0
execution:
  hold_time_s: 0.5
output:
  scene_png: false
  cloud_ply: false
