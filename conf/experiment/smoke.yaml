# @package _global_
# A reduced trial for tests and CI: fewer seeds, smaller images, shorter refinement.
sampling:
  n_seeds: 15
  refine_iterations: 1
cameras:
  width_px: 320
  height_px: 180
