"""Point-cloud operations shared by fusion methods: uniform resampling and surface variation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.types import RGBDView, SurfaceCloud

Float = NDArray[np.float64]


def local_geometry(points: Float, k: int = 16) -> tuple[Float, Float]:
    """Surface variation and PCA normal of each point's k-nearest-neighbour covariance.

    u = lambda_min / sum(lambda) (Pauly et al. 2002; eq. 4's u): 0 on a plane, 1/3 for an
    isotropic neighbourhood. The normal is the eigenvector of lambda_min, unoriented.
    Returns ``(u (N,), normals (N, 3))``.
    """
    n = len(points)
    if n == 0:
        return np.zeros(0), np.zeros((0, 3))
    k = min(k, n)
    _, idx = cKDTree(points).query(points, k=k)
    idx = np.asarray(idx).reshape(n, k)
    nb = points[idx]  # (N, k, 3)
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred) / k
    lam, vec = np.linalg.eigh(cov)  # ascending eigenvalues
    total = lam.sum(axis=1)
    u = np.where(total > 0, lam[:, 0] / np.maximum(total, 1e-30), 0.0)
    return u, vec[:, :, 0]


def voxel_resample(
    points: Float, normals: Float, variance: Float, voxel_m: float
) -> tuple[Float, Float, Float]:
    """Uniform resampling: one point per occupied voxel of size ``voxel_m`` (the mean of its
    points, their renormalised mean normal and their mean variance)."""
    if voxel_m <= 0:
        raise InputError(f"voxel_resample: voxel size must be positive, got {voxel_m}")
    if len(points) == 0:
        return points, normals, variance
    keys = np.floor(points / voxel_m).astype(np.int64)
    # One int64 key per voxel, ordered as the (x, y, z) keys are lexicographically, so the
    # output order is np.unique(keys, axis=0)'s at a fraction of its cost.
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat_keys = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat_keys, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    m = len(counts)
    p = np.stack([np.bincount(inverse, points[:, i], m) for i in range(3)], axis=1)
    nrm = np.stack([np.bincount(inverse, normals[:, i], m) for i in range(3)], axis=1)
    var = np.bincount(inverse, variance, m).astype(np.float64)
    p /= counts[:, None]
    var /= counts
    lens = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(lens > 1e-12, nrm / np.maximum(lens, 1e-12), 0.0)
    keep = lens[:, 0] > 1e-12
    return p[keep], nrm[keep], var[keep]


def make_cloud(
    points: Float,
    normals: Float,
    variance: Float,
    voxel_m: float,
    k_variation: int,
    pca_max_deg: float | None = None,
) -> SurfaceCloud:
    """Resample uniformly, attach surface variation, and refine normals: the common tail of
    every fusion.

    SDF-gradient normals are biased where a surface was seen only at grazing angles (the
    underside of a lying tool), so the normal is re-estimated by PCA of the ``k_variation``
    nearest resampled points and oriented to agree with the fused normal. That neighbourhood
    (16 points at 3 mm spacing reach about 7 mm out) is wider than a thin part is round: on a
    6.5 mm screwdriver shaft it spans the whole visible arc, and its flattest direction is
    straight up at every point, flanks included. With ``pca_max_deg`` the PCA normal replaces
    the fused one only where the two agree within that angle (it corrects the gradient's
    noise and grazing bias); where they disagree more, the neighbourhood is no plane at that
    scale and the fused normal stays. None refines every point.
    """
    p, n, v = voxel_resample(points, normals, variance, voxel_m)
    u, n_pca = local_geometry(p, k_variation)
    cos = np.einsum("ij,ij->i", n_pca, n)
    n_pca[cos < 0] *= -1.0
    if pca_max_deg is not None:
        fused = np.abs(cos) < np.cos(np.radians(pca_max_deg))
        n_pca[fused] = n[fused]
    return SurfaceCloud(p, n_pca, v, u)


def orient_toward_cameras(
    points: np.ndarray, normals: np.ndarray, views: Sequence[RGBDView]
) -> np.ndarray:
    """Flip normals that face away from every camera (a surface seen is seen from outside)."""
    eyes = np.stack([v.camera.T_world_cam[:3, 3] for v in views])
    to_eye = eyes[None, :, :] - points[:, None, :]
    facing = np.einsum("nj,nkj->nk", normals, to_eye)
    away = np.all(facing < 0, axis=1)
    out = normals.copy()
    out[away] *= -1.0
    lens = np.linalg.norm(out, axis=1, keepdims=True)
    return out / np.maximum(lens, 1e-12)


def voxel_block_grid(voxel_size_m: float, block_count: int) -> Any:
    """An Open3D sparse voxel grid on the CPU with ``tsdf``, ``weight`` (float32, 1 channel)
    and ``color`` (float32, 3 channels) attributes, 16^3 voxels per block; both fusions use
    this layout (the pSDF keeps its variance in a colour channel)."""
    import open3d as o3d
    import open3d.core as o3c

    return o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"),
        attr_dtypes=(o3c.float32, o3c.float32, o3c.float32),
        attr_channels=((1), (1), (3)),
        voxel_size=voxel_size_m,
        block_resolution=16,
        block_count=block_count,
        device=o3c.Device("CPU:0"),
    )


# Memory of the voxel block grid above: 16^3 voxels x (1 + 1 + 3) float32 = 80 KiB per block.
BLOCK_BYTES = 16**3 * 5 * 4
GRID_BUDGET_BYTES = 2 * 1024**3  # what one trial's grid may take (several workers share RAM)
MAX_BLOCKS = GRID_BUDGET_BYTES // BLOCK_BYTES  # 26214
BLOCKS_WHY = f"80 KiB per block: {MAX_BLOCKS} blocks = {GRID_BUDGET_BYTES / 1e9:.1f} GB"
# The masked pixels lie on the object on the tray (0.50 x 0.40 m floor): its seen surface is
# at most about this area, which bounds the blocks a view can touch ("the crop").
CROP_SURFACE_M2 = 0.25


def check_grid_budget(voxel_size_m: float, trunc_voxel_multiplier: float) -> None:
    """Refuse a voxel size and truncation band whose grid would outgrow the memory budget.

    Open3D's block hash map grows past ``block_count`` as blocks are touched: the band
    (2 x multiplier voxels thick) over the crop's surface needs about
    ``CROP_SURFACE_M2 / (16 v)^2 x (1 + 2 m / 16)`` blocks.
    """
    block_m = 16 * voxel_size_m
    blocks = CROP_SURFACE_M2 / block_m**2 * (1.0 + 2.0 * trunc_voxel_multiplier / 16.0)
    if blocks > MAX_BLOCKS:
        raise ConfigError(
            f"fusion.voxel_size_m: {voxel_size_m:g} m with fusion.trunc_voxel_multiplier="
            f"{trunc_voxel_multiplier:g} needs about {blocks:.0f} voxel blocks for a "
            f"{CROP_SURFACE_M2:g} m^2 surface on the tray ({blocks * BLOCK_BYTES / 1e9:.1f} GB); "
            f"expected at most {MAX_BLOCKS} ({GRID_BUDGET_BYTES / 1e9:.1f} GB): use larger voxels "
            "or a narrower band"
        )


def check_grid_memory(n_blocks: int, max_grid_mb: float, what: str) -> None:
    """Refuse a grid of ``n_blocks`` blocks that would exceed ``max_grid_mb`` (``what`` names
    the view or setting that asked for them)."""
    need_mb = n_blocks * BLOCK_BYTES / 2**20
    if need_mb > max_grid_mb:
        raise InputError(
            f"fusion: {what} needs {n_blocks} voxel blocks = {need_mb:.0f} MB, above "
            f"fusion.max_grid_mb={max_grid_mb:g} MB ({BLOCK_BYTES // 1024} KB per block of 16^3 "
            "voxels); mask the object, crop with fusion.depth_max_m, or raise the bound"
        )
