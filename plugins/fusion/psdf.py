"""Probabilistic SDF fusion (paper, Section III-A, eq. 1): every voxel holds N(d, sigma^2).

Each voxel near a measured surface keeps a Gaussian estimate of its signed distance. A view
measures ``d_sens = depth(pixel) - z_cam(voxel)`` (projective SDF, positive in front of the
surface, clipped to the truncation band) with variance ``sigma^2_sens`` from the sensor model,
and the voxel's estimate is merged with eq. 1 (:func:`gaussian_update`). The surface is the zero
crossing of the mean; the fused variance (its sensor part, below) interpolated there is the
point's uncertainty ``c`` of eq. 4.

Implementation ("revising Open3D", as the paper did): an Open3D tensor ``VoxelBlockGrid`` holds
the state, so block allocation, hashing and marching-cubes-style extraction (positions, SDF
gradient normals, interpolated attributes) are Open3D's; only the per-voxel update is ours, in
float32 torch operating in place on the grid's attribute buffers (Open3D's tensors share their
memory with numpy and torch on the CPU). The attributes are

- ``tsdf``: the mean d divided by the truncation distance (in [-1, 1], since every d_sens is
  clipped to the band and eq. 1 is a convex combination);
- ``weight``: the number of views that updated the voxel (extraction keeps voxels with more
  than ``weight_threshold`` of them, as for the TSDF baseline);
- ``color``: channel 0 the eq. 1 variance in mm^2 (the one that weights the next update),
  channel 1 the constant 1, channel 2 ``c`` in mm^2: the variance of the fused mean that the
  sensor alone explains (below; equal to channel 0 wherever no view measured the voxel from
  behind a surface). Open3D interpolates the colour of an extracted point linearly between the
  two voxels of its zero crossing (and rescales it by 1/255); dividing channel 2 by channel 1
  undoes any such rescaling, so ``c`` does not depend on Open3D's colour convention.

Occlusion (``occluded_std_ratio``, ours): a view measures a voxel behind the surface it saw
(``d_sens < 0``) with the variance ``s = v + (r d_sens)^2``, where ``v`` is the sensor's
variance: eq. 1 then weights it by ``1 / s``. ``c`` is the variance of that weighted mean
under the sensor variances alone, ``sum(v_i / s_i^2) / sum(1 / s_i)^2``, kept recursively as
``c_k = (c_{k-1} / sigma^4_{k-1} + v / s^2) sigma^4_k``; the occlusion term decides which
view to trust, it is no sensor noise, and left in ``c`` it would rise by up to
``(r voxel)^2`` with where the surface happens to cross the voxel grid.

A dense numpy grid plus a marching-cubes library was the alternative; it needs a new
dependency (no marching cubes ships in the environment) and memory for the whole bounding box,
while the block grid stores only the band, as the paper describes.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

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

# Shared with the baseline on purpose: both fusions orient SDF-gradient normals the same way.

Float = NDArray[np.float64]

_MM2_PER_M2 = 1e6
_MIN_VARIANCE_M2 = 1e-12  # keeps eq. 1 defined for ideal depth with a zero sampling term
_BLOCK = 16  # voxels per block edge (cloud_ops.voxel_block_grid)
_VOXELS_PER_BLOCK = _BLOCK**3
_STRIDE = 4  # pixel stride of Open3D's compute_unique_block_coordinates


@functools.cache
def _local_grid() -> NDArray[np.float32]:
    """(4096, 3) voxel offsets (x, y, z) inside a block, in Open3D's order (x fastest)."""
    i = np.arange(_VOXELS_PER_BLOCK)
    return np.stack([i % _BLOCK, (i // _BLOCK) % _BLOCK, i // _BLOCK**2], axis=1).astype(np.float32)


def gaussian_update(
    d_prev_m: Float, var_prev_m2: Float, d_sens_m: Float, var_sens_m2: Float
) -> tuple[Float, Float]:
    """Merge a measurement into a voxel's Gaussian signed-distance estimate (eq. 1).

    ``d_k = (d_{k-1} s2_sens + d_sens s2_{k-1}) / (s2_{k-1} + s2_sens)`` and
    ``s2_k = s2_{k-1} s2_sens / (s2_{k-1} + s2_sens)``. Arrays broadcast; all float64.
    A voxel with no estimate yet takes the measurement as it is (an infinite prior variance).

    >>> gaussian_update(np.array(0.0), np.array(1.0), np.array(3.0), np.array(2.0))
    (array(1.), array(0.66666667))
    """
    total = var_prev_m2 + var_sens_m2
    d = (d_prev_m * var_sens_m2 + d_sens_m * var_prev_m2) / total  # eq. 1
    var = var_prev_m2 * var_sens_m2 / total  # eq. 1
    return d, var


@dataclass(frozen=True)
class PsdfVoxels:
    """The observed voxels of a pSDF grid (state after integration, before extraction).

    Attributes:
        coords_world: (M, 3) float64 voxel positions, metres (Open3D's voxel convention: the
            sample point is the voxel's lower corner).
        mean_m: (M,) float64 fused signed distance d, metres, positive in front of the surface.
        variance_m2: (M,) float64 fused variance sigma^2 of eq. 1, m^2.
        n_views: (M,) float64 number of views that updated the voxel.
        c_m2: (M,) float64 the sensor-explained variance of the mean (``c``), m^2; equals
            ``variance_m2`` where no view saw the voxel from behind a surface.
    """

    coords_world: Float
    mean_m: Float
    variance_m2: Float
    n_views: Float
    c_m2: Float


class PsdfFusion:
    """Fuses masked depth of every view into a probabilistic SDF and extracts the surface.

    Args:
        voxel_size_m: voxel edge.
        trunc_voxel_multiplier: truncation band in voxels (trunc = multiplier x voxel). Only
            voxels of blocks within the band of a view's surface are stored; a voxel is
            updated when ``d_sens >= -trunc`` and ``d_sens`` is clipped to ``+trunc``.
        depth_max_m: depth beyond this is ignored.
        weight_threshold: a voxel is extracted when more than this many views updated it.
            1.0 (two views, as the TSDF baseline) by measurement: with 0.5 the surfaces seen
            by one grazing view made noisy normals, and 2 of 5 screwdriver trials failed.
        sample_spacing_m: spacing of the uniformly resampled output cloud.
        k_variation: neighbours for the surface-variation estimate.
        block_count: voxel blocks allocated at first (16^3 voxels each; the hash map grows).
        sampling_std_voxels: standard deviation, in voxels, of the projective SDF's own error
            (nearest-pixel lookup, linear interpolation at extraction), added in quadrature to
            the pixel's sigma^2_sens. It keeps sigma^2 > 0 for ideal depth and stops a few
            near-perfect pixels from making a voxel look exact (0: sensor variance only).
        occluded_std_ratio: ours, not the paper's: a measurement behind the surface the view
            saw (``d_sens < 0``) gets the standard deviation ``ratio x |d_sens|`` added in
            quadrature, so where views disagree, the one that saw the voxel's space outweighs
            the one to which it was hidden. 0 treats both alike (the paper's eq. 1 as
            written), which lets a confident view carve away what grazing views saw: the
            cup's inner wall, the dustpan's edges, a shaft's lower flanks (docs/fusion.md).
        normal_refine_max_deg: the PCA normal of the resampled cloud's neighbourhood replaces
            the SDF-gradient normal only where the two agree within this angle; None: always
            (:func:`~taskgrasp_plugins.fusion.cloud_ops.make_cloud`).
        max_grid_mb: the voxel grid may hold at most this many MB of blocks; a view that would
            need more is refused with the numbers (an unmasked view of a whole table would).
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
        sampling_std_voxels: Annotated[float, Range(0.0, 10.0)] = 0.25,
        occluded_std_ratio: Annotated[float, Range(0.0, 10.0)] = 1.0,
        normal_refine_max_deg: Annotated[float, Range(0.0, 90.0)] | None = 45.0,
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
        self.sampling_std_voxels = sampling_std_voxels
        self.occluded_std_ratio = occluded_std_ratio
        self.normal_refine_max_deg = normal_refine_max_deg
        self.max_grid_mb = max_grid_mb
        if block_count * BLOCK_BYTES / 2**20 > max_grid_mb:
            raise ConfigError(
                f"fusion.block_count: {block_count} blocks = "
                f"{block_count * BLOCK_BYTES / 2**20:.0f} MB exceed fusion.max_grid_mb="
                f"{max_grid_mb:g}"
            )

    @property
    def trunc_m(self) -> float:
        """Half-width of the truncation band, metres."""
        return self.trunc_voxel_multiplier * self.voxel_size_m

    def fuse(self, views: Sequence[RGBDView]) -> SurfaceCloud:
        """Fuse the object pixels (``mask``) of ``views`` into a world-frame cloud with the
        fused variance as ``uncertainty``."""
        vbg = self._integrate(views)
        pcd = vbg.extract_point_cloud(self.weight_threshold)
        if "positions" not in pcd.point or len(pcd.point.positions) == 0:
            raise InputError(
                "fusion: the pSDF holds no surface (too few overlapping views, or "
                f"fusion.weight_threshold={self.weight_threshold} too high?)"
            )
        points = pcd.point.positions.numpy().astype(np.float64)
        normals = pcd.point.normals.numpy().astype(np.float64)
        colors = pcd.point.colors.numpy().astype(np.float64)
        # Channel 1 carries the constant 1 through the same interpolation and rescaling.
        variance = colors[:, 2] / np.maximum(colors[:, 1], 1e-30) / _MM2_PER_M2
        # Open3D's normals are the SDF gradient, out of the object; orient stragglers toward
        # the cameras that saw them.
        normals = orient_toward_cameras(points, normals, views)
        return make_cloud(
            points,
            normals,
            variance,
            self.sample_spacing_m,
            self.k_variation,
            self.normal_refine_max_deg,
        )

    def integrate(self, views: Sequence[RGBDView]) -> PsdfVoxels:
        """Run the per-view updates only and return every observed voxel's estimate."""
        vbg = self._integrate(views)
        coords, flat = vbg.voxel_coordinates_and_flattened_indices()
        flat_np = flat.numpy()
        n = vbg.attribute("weight").reshape((-1,)).numpy()[flat_np].astype(np.float64)
        seen = n > 0
        tsdf = vbg.attribute("tsdf").reshape((-1,)).numpy()[flat_np].astype(np.float64)
        color = vbg.attribute("color").reshape((-1, 3)).numpy()[flat_np].astype(np.float64)
        return PsdfVoxels(
            coords.numpy().astype(np.float64)[seen],
            tsdf[seen] * self.trunc_m,
            color[seen, 0] / _MM2_PER_M2,
            n[seen],
            color[seen, 2] / _MM2_PER_M2,
        )

    # ----------------------------------------------------------------------------------------

    def _integrate(self, views: Sequence[RGBDView]):  # -> o3d.t.geometry.VoxelBlockGrid

        if not views:
            raise InputError("fusion: no views to fuse")
        vbg = voxel_block_grid(self.voxel_size_m, self.block_count)
        integrated = 0
        for view in views:
            if self._integrate_view(vbg, view):
                integrated += 1
        if integrated == 0:
            raise InputError(
                "fusion: no view has object pixels with depth (empty masks?); got "
                f"{len(views)} view(s), 0 masked pixels with 0 < depth <= "
                f"fusion.depth_max_m={self.depth_max_m}"
            )
        return vbg

    def _integrate_view(self, vbg, view: RGBDView) -> bool:
        """Eq. 1 for every voxel in the band of one view; False if the view has no pixels.

        Open3D allocates the blocks and lists their voxels; the update runs in float32 torch
        on the grid's own attribute buffers (zero-copy), so no voxel is copied per view.
        """
        import open3d as o3d
        import open3d.core as o3c
        import torch

        # Work on the mask's bounding box only: the crop's camera is the view's with the
        # principal point shifted, so every voxel sees the pixels it would in the full image.
        rows = np.flatnonzero(view.mask.any(axis=1))
        if len(rows) == 0:
            return False
        cols = np.flatnonzero(view.mask.any(axis=0))
        # Open3D's block allocation samples every 4th pixel of the image it is given; a crop
        # aligned to that grid, 4-pixel multiples on every side, allocates the same blocks.
        h_img, w_img = view.depth_m.shape
        r0, c0 = rows[0] // _STRIDE * _STRIDE, cols[0] // _STRIDE * _STRIDE
        r1 = min(h_img, r0 + -(-(rows[-1] + 1 - r0) // _STRIDE) * _STRIDE)
        c1 = min(w_img, c0 + -(-(cols[-1] + 1 - c0) // _STRIDE) * _STRIDE)
        depth = np.where(view.mask[r0:r1, c0:c1], view.depth_m[r0:r1, c0:c1], 0.0)
        depth = depth.astype(np.float32)
        depth[depth > self.depth_max_m] = 0.0
        if not depth.any():
            return False
        var_img = view.depth_var_m2[r0:r1, c0:c1]
        K = view.camera.intrinsics.K.copy()
        K[0, 2] -= c0
        K[1, 2] -= r0
        T_cam_world = invert(view.camera.T_world_cam)
        blocks = vbg.compute_unique_block_coordinates(
            o3d.t.geometry.Image(o3c.Tensor(depth)),
            o3c.Tensor(K, o3c.float64),
            o3c.Tensor(T_cam_world, o3c.float64),
            1.0,
            self.depth_max_m,
            self.trunc_voxel_multiplier,
        )
        hashmap = vbg.hashmap()
        check_grid_memory(
            hashmap.size() + len(blocks), self.max_grid_mb, f"view {view.camera.name!r}"
        )
        new_buf, is_new = hashmap.activate(blocks)
        fresh_blocks = new_buf.numpy()[is_new.numpy()]
        if len(fresh_blocks):
            # Fresh blocks may reuse memory; mark their voxels as never observed.
            vbg.attribute("weight").numpy()[fresh_blocks] = 0.0
        buf = hashmap.find(blocks)[0].numpy().astype(np.int64)
        keys = hashmap.key_tensor().numpy()[buf].astype(np.float32)
        # The grid's attribute buffers, shared with Open3D (fetched after activate, which may
        # have grown them).
        tsdf_attr = torch.from_numpy(vbg.attribute("tsdf").numpy()).view(-1)
        weight_attr = torch.from_numpy(vbg.attribute("weight").numpy()).view(-1)
        color_attr = torch.from_numpy(vbg.attribute("color").numpy()).view(-1, 3)

        # Camera coordinates of every voxel of the blocks, separably: voxel (x, y, z) of block
        # key k sits at (16 k + (x, y, z)) * voxel (Open3D's layout: flat index
        # block * 4096 + 256 z + 16 y + x), so p_cam = R p_block + t + R p_local.
        R = T_cam_world[:3, :3].astype(np.float32)
        t = T_cam_world[:3, 3].astype(np.float32)
        block_cam = torch.from_numpy(keys * (_BLOCK * self.voxel_size_m) @ R.T + t)  # (B, 3)
        local_cam = torch.from_numpy(_local_grid() * self.voxel_size_m @ R.T)  # (4096, 3)
        x = (block_cam[:, 0:1] + local_cam[None, :, 0]).view(-1)
        y = (block_cam[:, 1:2] + local_cam[None, :, 1]).view(-1)
        z = (block_cam[:, 2:3] + local_cam[None, :, 2]).view(-1)
        h, w = depth.shape
        front = z > 1e-6
        zs = torch.where(front, z, 1.0)
        u = torch.round(x * float(K[0, 0]) / zs + float(K[0, 2])).to(torch.int64)
        v = torch.round(y * float(K[1, 1]) / zs + float(K[1, 2])).to(torch.int64)
        inside = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        pix = torch.where(inside, v * w + u, 0)
        d_pix = torch.from_numpy(depth).view(-1)[pix]
        d_sens = d_pix - z
        trunc = self.trunc_m
        ok = inside & (d_pix > 0) & (d_sens >= -trunc)
        sel = torch.nonzero(ok).squeeze(1)
        if len(sel) == 0:
            return True
        pix = pix[sel]
        d_sens = torch.clamp(d_sens[sel], max=trunc)
        sampling_var = (self.sampling_std_voxels * self.voxel_size_m) ** 2
        # Gather the few pixels read from the float64 image (no full-image conversion).
        pix_np = pix.numpy()
        var_pix = var_img[pix_np // w, pix_np % w].astype(np.float32)
        sensor_var = torch.clamp(torch.from_numpy(var_pix) + sampling_var, min=_MIN_VARIANCE_M2)
        var_sens = sensor_var
        if self.occluded_std_ratio > 0:
            # Behind the surface this view saw, it measured an occlusion, not a distance: the
            # voxel may lie inside a thick part or in free space behind a thin one (a cup's
            # wall, a shaft's lower flank), so the doubt grows with the depth behind.
            behind = torch.clamp(-d_sens, min=0.0)
            var_sens = sensor_var + (self.occluded_std_ratio * behind) ** 2

        # Flat attribute index of each selected voxel: block * 4096 + local index.
        f = torch.from_numpy(buf)[sel // _VOXELS_PER_BLOCK] * _VOXELS_PER_BLOCK + (
            sel % _VOXELS_PER_BLOCK
        )
        n_prev = weight_attr[f]
        fresh = n_prev <= 0
        d_prev = torch.where(fresh, 0.0, tsdf_attr[f] * trunc)
        var_prev = torch.where(fresh, 1.0, color_attr[f, 0] / _MM2_PER_M2)
        d_new, var_new = gaussian_update(d_prev, var_prev, d_sens, var_sens)  # eq. 1
        d_new = torch.where(fresh, d_sens, d_new)
        var_new = torch.where(fresh, var_sens, var_new)
        # c: the weighted mean's variance under the sensor variances alone (module docstring).
        c_prev = torch.where(fresh, 0.0, color_attr[f, 2] / _MM2_PER_M2)
        c_new = (c_prev / var_prev**2 + sensor_var / var_sens**2) * var_new**2
        tsdf_attr[f] = torch.clamp(d_new / trunc, -1.0, 1.0)
        weight_attr[f] = n_prev + 1.0
        color_attr[f, 0] = var_new * _MM2_PER_M2
        color_attr[f, 1] = 1.0
        color_attr[f, 2] = torch.where(fresh, sensor_var, c_new) * _MM2_PER_M2
        return True


@hookimpl
def taskgrasp_register_fusion() -> dict[str, type]:
    """The probabilistic SDF of the paper (eq. 1), as ``fusion: {name: psdf}``."""
    return {"psdf": PsdfFusion}
