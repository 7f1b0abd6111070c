format: taskgrasp-exemplar
version: 1
class: spoon
task: handover
keypoints:
  handle_start:
  - 0.4587294745570332
  - 0.061169763560030455
  - 0.011171238003085128
  handle_end:
  - 0.4742296495522464
  - -0.06286364634503247
  - 0.018110212477648997
  tip:
  - 0.48126684753238236
  - -0.1191755437379056
  - 0.01846931685871765
links:
- - handle_start
  - handle_end
- - handle_end
  - tip
parts:
- bowl
source:
  instance: canonical_0
  object: spoon
  seed: 0
  cloud: sim
  sim: mujoco
  made_with:
    mesh_sha256: 1ceb4ea44ce191fc7e9bf0c76fa3606d54a06bdabd87ed44fb75fa60d88b62fc
    masks_from: segmentation
    segmentation:
      plane_distance_m: 0.004
      min_height_m: 0.006
      max_height_m: 0.4
      crop_radius_m: 0.0
      voxel_m: 0.003
      cluster_eps_m: 0.01
      cluster_min_points: 10
      pixel_tolerance_m: 0.006
      support_band_m: 0.005
      colour_distance: 0.04
    depth_noise:
      x_res_px: 1280
      hfov_deg: 65.0
      subpixel: 0.08
      baseline_mm: 55.0
      max_incidence_deg: 80.0
      combine: sum_of_squares
      enabled: true
      variance_from: measured
    fusion:
      name: psdf
      voxel_size_m: 0.002
      trunc_voxel_multiplier: 6.0
      depth_max_m: 2.0
      weight_threshold: 1.0
      sample_spacing_m: 0.003
      k_variation: 16
      block_count: 1000
      sampling_std_voxels: 0.25
      occluded_std_ratio: 1.0
      normal_refine_max_deg: 45.0
      max_grid_mb: 256.0
cloud: spoon__handover.npz
