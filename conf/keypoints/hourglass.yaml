# Stacked-hourglass keypoints triangulated over the views (docs/keypoints.md).
name: hourglass
weights: ""
device: cpu
threads: 1
peak_radius: 2
min_confidence: 0.05
min_views: 2
reprojection_gate_px: 8.0
depth_check_m: 0.04
