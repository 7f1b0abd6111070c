"""Open3D TSDF fusion (tensor ``VoxelBlockGrid``): the deterministic-weight baseline.

Curless & Levoy weighting, no uncertainty model: every point gets ``uncertainty = 0``, so the
uncertainty factor of eq. 4 is 1. The probabilistic SDF (eq. 1) is the alternative plugin.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Annotated

import numpy as np

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import invert
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import RGBDView, SurfaceCloud
from taskgrasp_core.validation import Range, checked
from taskgrasp_plugins.fusion.cloud_ops import (
    BLOCK_BYTES,
    BLOCKS_WHY,
    MAX_BLOCKS,
    check_grid_budget,
    check_grid_memory,
    make_cloud,
    orient_toward_cameras,
    voxel_block_grid,
)

log = logging.getLogger(__name__)


class TsdfFusion:
    """Integrates masked depth of every view into a sparse TSDF and extracts the surface.

    Args:
        voxel_size_m: TSDF voxel edge.
        trunc_voxel_multiplier: truncation band in voxels (sdf_trunc = multiplier x voxel).
        depth_max_m: depth beyond this is ignored.
        weight_threshold: minimum integration weight of an extracted surface voxel.
        sample_spacing_m: spacing of the uniformly resampled output cloud.
        k_variation: neighbours for the surface-variation estimate.
        block_count: voxel blocks allocated (16^3 voxels each).
        max_depth_std_m: pixels whose sensor-model standard deviation exceeds this are not
            integrated. Plain TSDF weighting cannot discount them, and at grazing incidence
            eq. 9 gives centimetres of error (0: keep every pixel).
        normal_refine_max_deg: the PCA normal replaces the TSDF-gradient normal only where
            the two agree within this angle; None (default): everywhere, as before the pSDF
            got this setting. The TSDF's gradient normals are noisier than the pSDF's (median
            error 24 against 13 degrees on the screwdriver), so it keeps PCA everywhere.
        max_grid_mb: the voxel grid may hold at most this many MB of blocks; a view that would
            need more is refused with the numbers.
    """

    @checked("fusion")
    def __init__(
        self,
        *,
        voxel_size_m: Annotated[float, Range(0.0002, 0.05)] = 0.002,
        trunc_voxel_multiplier: Annotated[float, Range(1.0, 32.0)] = 6.0,
        depth_max_m: Annotated[float, Range(0.0, 10.0, low_open=True)] = 2.0,
        weight_threshold: Annotated[float, Range(0.0, 1000.0)] = 1.0,
        sample_spacing_m: Annotated[float, Range(0.0002, 0.05)] = 0.003,
        # 1 or 2 neighbours give a degenerate covariance: every normal along one axis.
        k_variation: Annotated[int, Range(3, 256)] = 16,
        block_count: Annotated[int, Range(1, MAX_BLOCKS, why=BLOCKS_WHY)] = 1000,
        max_depth_std_m: Annotated[float, Range(0.0, 1.0)] = 0.0,
        normal_refine_max_deg: Annotated[float, Range(0.0, 90.0)] | None = None,
        max_grid_mb: Annotated[float, Range(0.0, 2048.0, low_open=True)] = 256.0,
    ) -> None:
        check_grid_budget(voxel_size_m, trunc_voxel_multiplier)
        self.voxel_size_m = voxel_size_m
        self.trunc_voxel_multiplier = trunc_voxel_multiplier
        self.depth_max_m = depth_max_m
        self.weight_threshold = weight_threshold
        self.sample_spacing_m = sample_spacing_m
        self.k_variation = k_variation
        self.block_count = block_count
        self.max_depth_std_m = max_depth_std_m
        self.normal_refine_max_deg = normal_refine_max_deg
        grid_mb = block_count * BLOCK_BYTES / 2**20
        if max_grid_mb <= 0 or grid_mb > max_grid_mb:
            raise ConfigError(
                f"fusion.max_grid_mb: {max_grid_mb:g} MB must be positive and hold "
                f"fusion.block_count={block_count} blocks ({grid_mb:.0f} MB)"
            )
        self.max_grid_mb = max_grid_mb

    def fuse(self, views: Sequence[RGBDView]) -> SurfaceCloud:
        """Fuse the object pixels (``mask``) of ``views`` into a world-frame cloud."""
        import open3d as o3d
        import open3d.core as o3c

        if not views:
            raise InputError("fusion: no views to fuse")
        vbg = voxel_block_grid(self.voxel_size_m, self.block_count)
        integrated = 0
        skipped: list[str] = []
        for view in views:
            # Open3D raises "No block is touched" for a view whose every pixel lies beyond
            # depth_max_m: such a view is skipped and named if no view is left.
            keep = view.mask & (view.depth_m > 0) & (view.depth_m <= self.depth_max_m)
            if self.max_depth_std_m > 0:
                keep = keep & (view.depth_var_m2 <= self.max_depth_std_m**2)
            depth = np.where(keep, view.depth_m, 0.0).astype(np.float32)
            if not np.any(depth > 0):
                skipped.append(view.camera.name)
                continue
            depth_img = o3d.t.geometry.Image(o3c.Tensor(depth))
            color_img = o3d.t.geometry.Image(o3c.Tensor(view.rgb.astype(np.float32) / 255.0))
            K = o3c.Tensor(view.camera.intrinsics.K, o3c.float64)
            T_cam_world = o3c.Tensor(invert(view.camera.T_world_cam), o3c.float64)
            blocks = vbg.compute_unique_block_coordinates(
                depth_img, K, T_cam_world, 1.0, self.depth_max_m, self.trunc_voxel_multiplier
            )
            check_grid_memory(
                vbg.hashmap().size() + len(blocks), self.max_grid_mb, f"view {view.camera.name!r}"
            )
            vbg.integrate(
                blocks,
                depth_img,
                color_img,
                K,
                K,
                T_cam_world,
                1.0,
                self.depth_max_m,
                self.trunc_voxel_multiplier,
            )
            integrated += 1
        if integrated == 0:
            raise InputError(
                f"fusion: no view has object pixels with 0 < depth <= fusion.depth_max_m="
                f"{self.depth_max_m:g} (empty masks, or the object beyond depth_max_m?); "
                f"views skipped: {skipped}"
            )
        if skipped:
            log.warning(
                "fusion: %d of %d views skipped, no object pixels with 0 < depth <= "
                "fusion.depth_max_m=%g: %s", len(skipped), len(views), self.depth_max_m, skipped
            )  # fmt: skip
        pcd = vbg.extract_point_cloud(self.weight_threshold)
        if "positions" not in pcd.point or len(pcd.point.positions) == 0:
            raise InputError("fusion: the TSDF holds no surface (too few overlapping views?)")
        points = pcd.point.positions.numpy().astype(np.float64)
        normals = pcd.point.normals.numpy().astype(np.float64)
        # Open3D's normals are the TSDF gradient: they point out of the object (SDF grows
        # outward). Orient any stragglers toward the cameras that saw them.
        normals = orient_toward_cameras(points, normals, views)
        return make_cloud(
            points,
            normals,
            np.zeros(len(points)),
            self.sample_spacing_m,
            self.k_variation,
            self.normal_refine_max_deg,
        )


@hookimpl
def taskgrasp_register_fusion() -> dict[str, type]:
    """The Open3D TSDF baseline, as ``fusion: {name: tsdf}``."""
    return {"tsdf": TsdfFusion}
