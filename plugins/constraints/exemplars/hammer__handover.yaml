format: taskgrasp-exemplar
version: 1
class: hammer
task: handover
keypoints:
  handle_start:
  - 0.602821168470721
  - -0.14620646319340866
  - 0.021490962904495856
  handle_end:
  - 0.48666441171282576
  - 0.13038997123859516
  - 0.02291234216049054
  face:
  - 0.43478025589331015
  - 0.12486230300944078
  - 0.02448690840063928
links:
- - handle_start
  - handle_end
- - handle_end
  - face
parts:
- head
source:
  instance: canonical_0
  object: hammer
  seed: 0
  cloud: sim
  sim: mujoco
  made_with:
    mesh_sha256: 3fe1501d1202e5b205bcb4616f40325417a6b741771b8205da34a939d62b365f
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
cloud: hammer__handover.npz
