# Probabilistic SDF (paper eq. 1): Gaussian N(d, sigma^2) per voxel; c of eq. 4 = fused variance.
name: psdf
voxel_size_m: 0.002
trunc_voxel_multiplier: 6.0
depth_max_m: 2.0
weight_threshold: 1.0
sample_spacing_m: 0.003
k_variation: 16
block_count: 1000
sampling_std_voxels: 0.25
occluded_std_ratio: 1.0  # ours: behind-the-surface measurements get std ratio x depth behind
normal_refine_max_deg: 45.0  # PCA normal only where within 45 deg of the SDF gradient's
max_grid_mb: 256.0
