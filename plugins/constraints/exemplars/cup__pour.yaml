format: taskgrasp-exemplar
version: 1
class: cup
task: pour
keypoints:
  top:
  - 0.4724586425544026
  - -0.013464870021657109
  - 0.10499562877205364
  bottom:
  - 0.4724584125688841
  - -0.013463408094121006
  - 0.009995628783580611
  handle:
  - 0.4810147820569235
  - -0.08193163245598353
  - 0.06081955443791987
links:
- - top
  - bottom
- - top
  - handle
- - bottom
  - handle
parts:
- cup_handle
source:
  instance: canonical_0
  object: cup
  seed: 0
  cloud: sim
  sim: mujoco
  made_with:
    mesh_sha256: 545ceb41cf1080e34dc3f0ba0c1dc75da202d31f21910700a8cd4181c50a1730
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
cloud: cup__pour.npz
