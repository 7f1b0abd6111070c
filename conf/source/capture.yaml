# A recorded capture folder (docs/capture.md): `taskgrasp source=capture source.path=DIR`.
# Nothing is executed (executor=none) and the keypoints come from the detector, since a
# recording has no ground truth; choose others on the command line after source=capture.
defaults:
  - override /executor@_global_.executor: none
  - override /keypoints@_global_.keypoints: hourglass
name: capture
path: ???
masks: auto          # auto: the capture's masks if every frame has one, else segment; capture; segment
segmentation:        # taskgrasp_core.segmentation: support-plane RANSAC + DBSCAN above it
  plane_distance_m: 0.004
  min_height_m: 0.006
  max_height_m: 0.4
  crop_radius_m: 0.0
  voxel_m: 0.003
  cluster_eps_m: 0.01
  cluster_min_points: 10
  pixel_tolerance_m: 0.006
  support_band_m: 0.005
  colour_distance: 0.04  # step 6: plane pixels of another colour join the mask (0: off)
