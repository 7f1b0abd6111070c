# Open3D TSDF (tensor VoxelBlockGrid); no uncertainty model (c = 0 in eq. 4).
name: tsdf
voxel_size_m: 0.002
trunc_voxel_multiplier: 6.0
depth_max_m: 2.0
weight_threshold: 1.0
sample_spacing_m: 0.003
k_variation: 16
block_count: 1000
max_depth_std_m: 0.0
normal_refine_max_deg: null  # PCA normal everywhere (the pSDF: 45)
max_grid_mb: 256.0
