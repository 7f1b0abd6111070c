format: taskgrasp-exemplar
version: 1
class: screwdriver
task: handover
keypoints:
  handle_start:
  - 0.46477809433925976
  - 0.06914068785892756
  - 0.030859036550487703
  handle_end:
  - 0.47712571681855176
  - -0.029665504099786234
  - 0.02164640122031843
  tip:
  - 0.4894733392978437
  - -0.12847169605850003
  - 0.012433765890149152
links:
- - handle_start
  - handle_end
- - handle_end
  - tip
parts:
- shaft
source:
  instance: canonical_0
  object: screwdriver
  seed: 0
  cloud: sim
  sim: mujoco
  made_with:
    mesh_sha256: 0b80781480e103ab2ba6f588f02b65b5e06f4a981a745e66672eb3e26cbc101f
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
cloud: screwdriver__handover.npz
