format: taskgrasp-exemplar
version: 1
class: dustpan
task: handover
keypoints:
  handle_start:
  - 0.6909364379323949
  - 0.02871677224651763
  - 0.06995624738609323
  handle_end:
  - 0.5735969697655178
  - 0.0035810611971333417
  - 0.05496807737250167
links:
- - handle_start
  - handle_end
parts:
- pan
source:
  instance: canonical_0
  object: dustpan
  seed: 0
  cloud: sim
  sim: mujoco
  made_with:
    mesh_sha256: 09e4ae5a994fa5eb83a1bdbc91d1aa3c650c72f5e522f8d87fd8bcf7083e95e7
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
cloud: dustpan__handover.npz
