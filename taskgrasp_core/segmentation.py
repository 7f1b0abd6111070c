"""Object masks for views that have none: remove the support plane, cluster what is above it.

Dependency-light (numpy, SciPy and scikit-learn only, so the masks do not change with an
Open3D release; the paper's Detectron2 can be a plugin later). The
method, for the views of one rig that all look at one object on a plane:

1. back-project every second pixel (rows and columns) with depth into the world and thin the
   points on a voxel grid (``voxel_m``);
2. fit the support plane by RANSAC (:func:`fit_plane_ransac`, seeded, inliers within
   ``plane_distance_m``) to the points within ``support_band_m`` of the plane height the capture
   states, so a table below (the tray floor is 1 cm above the table) or a wall beside does not
   win; the fitted plane must be within 10 degrees of horizontal;
3. keep the points between ``min_height_m`` and ``max_height_m`` above the fitted plane (and,
   when ``crop_radius_m`` > 0, within that horizontal distance of the rig's focus point, the
   least-squares intersection of the optical axes);
4. cluster them with DBSCAN (scikit-learn's: ``cluster_eps_m``,
   ``cluster_min_points``) and take the cluster that comes closest to the focus point (the
   object the cameras were aimed at; tray walls and clutter lie farther out);
5. project back: a pixel (every pixel in the image rectangle of the cluster's bounding box) is
   on the object when its back-projected point lies within
   ``pixel_tolerance_m`` of a point of that cluster and more than ``plane_distance_m`` above
   the plane.

6. grow by colour (``colour_distance`` > 0): a pixel on the plane (within
   ``plane_distance_m``) whose chromaticity lies farther than ``colour_distance`` (and six
   robust deviations) from the median chromaticity of the plane's pixels in that view joins
   the mask where it connects to it in the image, so a thin part lying flat (a dustpan's pan,
   a spoon's handle), which has no height to tell it from the plane, keeps its colour's
   pixels; chromaticity leaves shadows on the support.

Without step 6 (or on an object of the support's own colour) the object's lowest
``plane_distance_m`` is lost with the plane; a grasp cannot reach there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError
from taskgrasp_core.types import RGBDView
from taskgrasp_core.validation import Range, check_fields, check_order

Float = NDArray[np.float64]
Bool = NDArray[np.bool_]

_MAX_TILT_DEG = 10.0


@dataclass(frozen=True)
class SegmentationSettings:
    """Settings of :func:`segment_views` (module docstring, steps 1-5)."""

    plane_distance_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.004
    min_height_m: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.006
    max_height_m: Annotated[float, Range(0.0, 5.0, low_open=True)] = 0.4
    crop_radius_m: Annotated[float, Range(0.0, 10.0)] = 0.0
    voxel_m: Annotated[float, Range(0.0002, 0.05)] = 0.003
    cluster_eps_m: Annotated[float, Range(0.0, 0.2, low_open=True)] = 0.01
    cluster_min_points: Annotated[int, Range(1, 100000)] = 10
    pixel_tolerance_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.006
    support_band_m: Annotated[float, Range(0.0, 0.5, low_open=True)] = 0.005
    # Step 6: pixels on the support plane whose chromaticity differs from the support's by
    # more than this (and by more than 6 of its median absolute deviations) join the mask
    # where they touch it (0 turns step 6 off).
    colour_distance: Annotated[float, Range(0.0, 1.0)] = 0.04

    def __post_init__(self) -> None:
        check_fields(self, "source.segmentation")
        check_order(
            "source.segmentation.min_height_m",
            self.min_height_m,
            "source.segmentation.max_height_m",
            self.max_height_m,
        )


@dataclass(frozen=True)
class Segmentation:
    """What :func:`segment_views` found.

    Attributes:
        masks: one (H, W) bool mask per view.
        plane: (4,) float64 ``a, b, c, d`` of the fitted support plane ``a x + b y + c z + d =
            0`` (unit normal, pointing up).
        plane_z_m: the fitted plane's height at the focus point.
        focus_world: (3,) float64 the rig's focus point.
        n_clusters: clusters DBSCAN found above the plane.
        object_points_world: (M, 3) float64 the chosen cluster's (thinned) points.
    """

    masks: tuple[Bool, ...]
    plane: Float
    plane_z_m: float
    focus_world: Float
    n_clusters: int
    object_points_world: Float


def back_project(
    view: RGBDView, stride: int = 1, roi: tuple[int, int, int, int] | None = None
) -> tuple[Float, NDArray[np.int64]]:
    """World points of the pixels with depth and their flat pixel indices (into the full
    image), every ``stride``-th pixel of the region ``roi = (row0, row1, col0, col1)``."""
    intr = view.camera.intrinsics
    r0, r1, c0, c1 = roi if roi is not None else (0, intr.height_px, 0, intr.width_px)
    rows = np.arange(r0, r1, stride)
    cols = np.arange(c0, c1, stride)
    d = view.depth_m[np.ix_(rows, cols)]
    vi, ui = np.nonzero(d > 0)
    z = d[vi, ui]
    v, u = rows[vi].astype(np.float64), cols[ui].astype(np.float64)
    p_cam = np.stack(
        [(u - intr.cx_px) / intr.fx_px * z, (v - intr.cy_px) / intr.fy_px * z, z], axis=1
    )
    T = view.camera.T_world_cam
    flat = rows[vi] * intr.width_px + cols[ui]
    return p_cam @ T[:3, :3].T + T[:3, 3], flat.astype(np.int64)


def _roi(view: RGBDView, lo: Float, hi: Float) -> tuple[int, int, int, int] | None:
    """The pixel rectangle that the world box [lo, hi] projects into (None if behind)."""
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    T = np.linalg.inv(view.camera.T_world_cam)
    p = corners @ T[:3, :3].T + T[:3, 3]
    if np.any(p[:, 2] <= 1e-6):
        return None
    intr = view.camera.intrinsics
    u = intr.fx_px * p[:, 0] / p[:, 2] + intr.cx_px
    v = intr.fy_px * p[:, 1] / p[:, 2] + intr.cy_px
    c0, c1 = int(max(0, np.floor(u.min()))), int(min(intr.width_px, np.ceil(u.max()) + 1))
    r0, r1 = int(max(0, np.floor(v.min()))), int(min(intr.height_px, np.ceil(v.max()) + 1))
    if c0 >= c1 or r0 >= r1:
        return (0, 0, 0, 0)
    return r0, r1, c0, c1


def focus_point(views: Sequence[RGBDView]) -> Float:
    """Least-squares intersection of the cameras' optical axes (the point they look at)."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for v in views:
        T = v.camera.T_world_cam
        o, a = T[:3, 3], T[:3, 2]
        P = np.eye(3) - np.outer(a, a)
        A += P
        b += P @ o
    if len(views) < 2 or abs(np.linalg.det(A)) < 1e-9:
        # One camera (or parallel axes): the point 0.5 m along the first camera's axis.
        T = views[0].camera.T_world_cam
        return np.asarray(T[:3, 3] + 0.5 * T[:3, 2], dtype=np.float64)
    return np.asarray(np.linalg.solve(A, b), dtype=np.float64)


def _inside(points: Float, box: tuple[float, float, float, float] | None) -> Bool:
    """Which ``points`` (N, 3) lie inside the xy rectangle ``box`` (all of them without one)."""
    if box is None:
        return np.ones(len(points), bool)
    x0, x1, y0, y1 = box
    x, y = points[:, 0], points[:, 1]
    return (x > x0) & (x < x1) & (y > y0) & (y < y1)


def voxel_means(points: Float, voxel_m: float) -> Float:
    """One point per occupied voxel of size ``voxel_m``: the mean of its points, voxels in
    lexicographic order of their indices (deterministic, whatever library version)."""
    key = np.floor(points / voxel_m).astype(np.int64)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inv, points)
    return sums / counts[:, None]


def fit_plane_ransac(
    points: Float, distance_m: float, iterations: int = 1000, seed: int = 0
) -> Float:
    """``(a, b, c, d)`` of the plane ``a x + b y + c z + d = 0`` (unit normal) that most of
    ``points`` lie within ``distance_m`` of: RANSAC over ``iterations`` triples drawn by a
    seeded generator, then least squares on the best triple's inliers. Numpy only, so the
    same points give the same plane with every library version."""
    rng = np.random.default_rng(seed)
    n = len(points)
    idx = rng.integers(0, n, size=(iterations, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-12
    normals, a = normals[ok] / norm[ok, None], a[ok]
    offsets = -np.einsum("ij,ij->i", normals, a)
    best, best_count = 0, -1
    for k in range(0, len(normals), 100):  # 100 hypotheses x every point at a time
        d = np.abs(points @ normals[k : k + 100].T + offsets[k : k + 100])
        counts = (d < distance_m).sum(axis=0)
        j = int(np.argmax(counts))
        if counts[j] > best_count:
            best, best_count = k + j, int(counts[j])
    inliers = points[np.abs(points @ normals[best] + offsets[best]) < distance_m]
    centre = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centre, full_matrices=False)
    normal = vt[2]
    return np.array([*normal, -float(normal @ centre)])


def _chromaticity(rgb: NDArray[np.uint8]) -> Float:
    """(..., 3) chromaticity r, g, b / (r + g + b): unchanged by shading and shadows."""
    c = rgb.astype(np.float64) + 1.0
    return c / c.sum(axis=-1, keepdims=True)


def _grow_by_colour(
    view: RGBDView,
    mask: Bool,
    plane: Float,
    s: SegmentationSettings,
    workspace_xy_m: tuple[float, float, float, float] | None,
) -> Bool:
    """Step 6: ``mask`` plus the pixels on the support plane (within ``plane_distance_m``)
    whose colour is not the support's, where they connect to ``mask`` in the image.

    A thin, flat part lying on the plane (a dustpan's pan, a spoon's handle) has no height to
    tell it from the plane, but it has a colour: the support's colour model is the median
    chromaticity of the plane's pixels in this view (chromaticity, so shadows stay support).
    """
    import cv2

    h_img, w_img = mask.shape
    pts, flat = back_project(view)
    height = pts @ plane[:3] + plane[3]
    on_plane = (np.abs(height) <= s.plane_distance_m) & _inside(pts, workspace_xy_m)
    on_plane &= ~mask.reshape(-1)[flat]
    if on_plane.sum() < 50:
        return mask
    chroma = _chromaticity(view.rgb.reshape(-1, 3)[flat[on_plane]])
    median = np.median(chroma, axis=0)
    dist = np.linalg.norm(chroma - median, axis=1)
    mad = float(np.median(dist))
    other = dist > max(s.colour_distance, 6.0 * 1.4826 * mad)
    cand = np.zeros(h_img * w_img, bool)
    cand[flat[on_plane][other]] = True
    both = (cand.reshape(h_img, w_img) | mask).astype(np.uint8)
    n, raw = cv2.connectedComponents(both, connectivity=8)
    labels = np.asarray(raw, dtype=np.int64)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[mask])] = True
    keep[0] = False
    grown: Bool = keep[labels]
    return grown


def segment_views(
    views: Sequence[RGBDView],
    support_z_m: float,
    settings: SegmentationSettings,
    workspace_xy_m: tuple[float, float, float, float] | None = None,
) -> Segmentation:
    """Masks of the object the rig looks at (module docstring). Raises InputError naming the
    frames when nothing stands on the support plane in any view.

    ``workspace_xy_m`` = ``(x_min, x_max, y_min, y_max)`` (world, metres), when given, is where
    objects can stand (a bin's floor inside its walls, as a robot cell knows it): points
    outside it are neither clustered (step 4) nor masked (step 5), so an object lying close to
    a wall is not merged with it.
    """
    from scipy.spatial import cKDTree
    from sklearn.cluster import DBSCAN

    s = settings
    names = [v.camera.name for v in views]
    # Plane and clusters from every 2nd pixel (a quarter of the points, finer than voxel_m at
    # the rig's distance); the masks from every pixel near the chosen cluster.
    pts_per_view = [back_project(v, stride=2) for v in views]
    all_pts = np.concatenate([p for p, _ in pts_per_view]) if views else np.zeros((0, 3))
    if len(all_pts) == 0:
        raise InputError(f"segmentation: no pixel with depth in frames {names}")
    thin = voxel_means(all_pts, s.voxel_m)
    band = np.abs(thin[:, 2] - support_z_m) < s.support_band_m
    if band.sum() < 3:
        raise InputError(
            f"segmentation: no points within {s.support_band_m} m of the support plane "
            f"z = {support_z_m} m in frames {names}; is support_plane.z_m right?"
        )
    plane = fit_plane_ransac(thin[band], s.plane_distance_m)
    if plane[2] < 0:
        plane = -plane
    tilt = np.degrees(np.arccos(np.clip(plane[2], -1.0, 1.0)))
    if tilt > _MAX_TILT_DEG:
        raise InputError(
            f"segmentation: the support plane fitted near z = {support_z_m} m is tilted "
            f"{tilt:.1f} degrees from horizontal (at most {_MAX_TILT_DEG}); the capture's "
            "world z must be normal to the support plane"
        )
    focus = focus_point(views)
    height = thin @ plane[:3] + plane[3]
    keep = (height > s.min_height_m) & (height < s.max_height_m)
    if s.crop_radius_m > 0:
        keep &= np.linalg.norm(thin[:, :2] - focus[:2], axis=1) < s.crop_radius_m
    keep &= _inside(thin, workspace_xy_m)
    above = thin[keep]
    plane_z = float(-(plane[3] + plane[0] * focus[0] + plane[1] * focus[1]) / plane[2])
    if len(above) < s.cluster_min_points:
        raise InputError(
            f"segmentation: nothing stands on the support plane (z = {plane_z:.4f} m) in "
            f"frames {names}: {len(above)} points between {s.min_height_m} and "
            f"{s.max_height_m} m above it; the object is outside every view"
        )
    labels = DBSCAN(eps=s.cluster_eps_m, min_samples=s.cluster_min_points).fit_predict(above)
    n_clusters = int(labels.max()) + 1 if len(labels) else 0
    if n_clusters == 0:
        raise InputError(
            f"segmentation: no cluster of {s.cluster_min_points}+ points above the support "
            f"plane in frames {names} (source.segmentation.cluster_eps_m={s.cluster_eps_m})"
        )
    dist = np.linalg.norm(above - focus, axis=1)
    best = min(range(n_clusters), key=lambda k: float(dist[labels == k].min()))
    obj = above[labels == best]
    tree = cKDTree(obj)
    lo = obj.min(axis=0) - s.pixel_tolerance_m
    hi = obj.max(axis=0) + s.pixel_tolerance_m
    masks = []
    for view in views:
        mask = np.zeros(view.depth_m.size, bool)
        pts, flat = back_project(view, roi=_roi(view, lo, hi))
        # Only pixels above the plane and inside the cluster's box can be within tolerance.
        h = pts @ plane[:3] + plane[3]
        box = np.all((pts > lo) & (pts < hi), axis=1) & _inside(pts, workspace_xy_m)
        near = np.flatnonzero((h > s.plane_distance_m) & box)
        if len(near):
            d, _ = tree.query(pts[near], distance_upper_bound=s.pixel_tolerance_m)
            mask[flat[near[np.isfinite(d)]]] = True
        mask_img: Bool = mask.reshape(view.depth_m.shape)
        if s.colour_distance > 0 and mask_img.any():
            mask_img = _grow_by_colour(view, mask_img, plane, s, workspace_xy_m)
        masks.append(mask_img)
    return Segmentation(tuple(masks), plane, plane_z, focus, n_clusters, obj)
