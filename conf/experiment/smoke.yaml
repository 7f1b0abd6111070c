# @package _global_
# A reduced trial for tests and CI: one refinement iteration, smaller images, no scene picture
# of the hold. The protocol (lift 10 cm, hold 10 s) is unchanged.
sampling:
  refine_iterations: 1
cameras:
  width_px: 480
  height_px: 270
