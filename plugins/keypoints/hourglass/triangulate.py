"""Multi-view triangulation of one keypoint: confidence-weighted DLT with outlier rejection.

Each view contributes a detection ``uv`` (image pixels, OpenCV axes) with a confidence ``w`` and
its projection matrix ``P = K [R | t]`` (``T_cam_world = inv(T_world_cam)``). Steps:

1. Views with ``w < min_confidence`` are dropped; fewer than ``min_views`` left -> missing.
2. RANSAC over all view pairs: each pair's two-view DLT point, in front of both cameras, is
   scored by the summed confidence of the views that reproject within ``gate_px`` of it.
3. The best hypothesis is refined by a weighted DLT on its inliers (rows scaled by ``w``);
   fewer than ``min_views`` inliers -> missing ("views disagree").
4. Depth check: the point must lie within ``depth_check_m`` of the object's surface points
   back-projected from the masked depth pixels (the keypoints are on or inside the object, a
   few centimetres from its surface at most); otherwise -> missing.

The keypoint's confidence is the summed confidence of the inlier views divided by the number of
views offered, in [0, 1]: 1 only when every view saw it with full confidence.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert
from taskgrasp_core.types import CameraSpec, RGBDView

Float = NDArray[np.float64]


def projection_matrix(camera: CameraSpec) -> Float:
    """3x4 ``P = K [R | t]`` mapping homogeneous world points to homogeneous pixels."""
    return camera.intrinsics.K @ invert(camera.T_world_cam)[:3, :]


def dlt(P: Sequence[Float], uv: Float, weights: Float | None = None) -> Float:
    """Weighted linear triangulation (DLT) of one point from >= 2 views.

    Args:
        P: 3x4 projection matrices, one per view.
        uv: (V, 2) pixels.
        weights: (V,) row weights (confidences); 1 when None.

    Returns:
        (3,) world point. Each view gives the rows ``u P3 - P1`` and ``v P3 - P2``, normalised
        to unit length before weighting so that the weights, not the depth, decide the influence.
    """
    uv = np.asarray(uv, dtype=np.float64)
    w = np.ones(len(uv)) if weights is None else np.asarray(weights, dtype=np.float64)
    rows = []
    for Pi, (u, v), wi in zip(P, uv, w, strict=True):
        for r in (u * Pi[2] - Pi[0], v * Pi[2] - Pi[1]):
            rows.append(wi * r / max(np.linalg.norm(r), 1e-12))
    _, _, Vt = np.linalg.svd(np.asarray(rows))
    X = Vt[-1]
    return X[:3] / X[3]


def reproject(P: Sequence[Float], X: Float) -> tuple[Float, Float]:
    """(V, 2) pixels and (V,) depth (third homogeneous coordinate; > 0 in front) of ``X``."""
    h = np.stack([Pi @ np.append(X, 1.0) for Pi in P])
    return h[:, :2] / h[:, 2:3], h[:, 2]


@dataclass(frozen=True)
class Triangulated:
    """The result for one keypoint: ``point_world`` (3,) or None with ``reason``."""

    point_world: Float | None
    confidence: float
    inliers: tuple[int, ...]
    reason: str = ""


def triangulate(
    P: Sequence[Float],
    uv: Float,
    confidence: Float,
    *,
    min_confidence: float = 0.3,
    min_views: int = 2,
    gate_px: float = 8.0,
) -> Triangulated:
    """Robust triangulation of one keypoint (steps 1-3 of the module docstring)."""
    uv = np.asarray(uv, dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64)
    n = len(uv)
    ok = np.flatnonzero(conf >= min_confidence)
    if len(ok) < min_views:
        return Triangulated(
            None,
            0.0,
            (),
            f"confident (>= {min_confidence}) in {len(ok)} of {n} views; needs {min_views}",
        )
    best: tuple[float, tuple[int, ...]] = (-1.0, ())
    for a, b in itertools.combinations(ok, 2):
        X = dlt([P[a], P[b]], uv[[a, b]])
        px, z = reproject([P[i] for i in ok], X)
        if z[list(ok).index(a)] <= 0 or z[list(ok).index(b)] <= 0:
            continue
        err = np.linalg.norm(px - uv[ok], axis=1)
        inl = tuple(int(i) for i, e, zi in zip(ok, err, z, strict=True) if e < gate_px and zi > 0)
        score = float(conf[list(inl)].sum())
        if score > best[0]:
            best = (score, inl)
    inl = best[1]
    if len(inl) < min_views:
        return Triangulated(
            None,
            0.0,
            inl,
            f"the {len(ok)} confident views disagree (no {min_views} agree within {gate_px} px)",
        )
    X = dlt([P[i] for i in inl], uv[list(inl)], conf[list(inl)])
    # The refined point may push a marginal view out of the gate; keep the RANSAC verdict.
    return Triangulated(X, float(conf[list(inl)].sum() / n), inl)


def object_surface_points(views: Sequence[RGBDView], per_view: int = 3000) -> Float:
    """(N, 3) world points back-projected from the masked, valid depth pixels of ``views``
    (at most ``per_view`` each, evenly strided)."""
    out = []
    for v in views:
        ys, xs = np.nonzero(v.mask & (v.depth_m > 0))
        if len(xs) == 0:
            continue
        step = max(1, len(xs) // per_view)
        ys, xs = ys[::step], xs[::step]
        i = v.camera.intrinsics
        z = v.depth_m[ys, xs]
        p = np.stack([(xs - i.cx_px) * z / i.fx_px, (ys - i.cy_px) * z / i.fy_px, z], axis=1)
        T = v.camera.T_world_cam
        out.append(p @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))
