"""Aligning a scan to the object frame of its class (docs/objects.md, "Object frame").

Tools (every class with ``handle_start`` and ``handle_end``): the object rests on the stable
facet of its convex hull that puts the centre of mass lowest (the resting face, down), and x
is the principal axis of the vertices projected onto that face, pointing from
``handle_start`` toward ``handle_end``. Cups: z from ``bottom`` to ``top``, x toward the
``handle``. The origin is the footprint's bounding-box centre (tools) or below the ``bottom``
keypoint (cups), on the lowest point.

``T_obj_in`` maps the input coordinates (the spec's mesh frame after ``units``, ``up_axis``
and ``scale``: metres) into the object frame: ``p_obj = T_obj_in @ p_in``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from taskgrasp_core.errors import InputError
from taskgrasp_plugins.objects import meshing as mg

Float = NDArray[np.float64]


def _unit(v: Float) -> Float:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise InputError(f"frame alignment: cannot normalise a zero vector {v.tolist()}")
    return v / n


def _in_polygon(points2: Float, p2: Float) -> bool:
    """Whether ``p2`` lies inside the convex hull of ``points2`` (2D)."""
    try:
        hull = ConvexHull(points2)
    except Exception:
        return False
    return bool(np.all(hull.equations[:, :2] @ p2 + hull.equations[:, 2] <= 1e-9))


def resting_normal(V: Float, com: Float) -> Float:
    """Outward normal of the stable hull facet with the lowest centre of mass above it."""
    hull = ConvexHull(V)
    best, best_h = None, np.inf
    planes = np.round(hull.equations, 6)
    for plane in np.unique(planes, axis=0):
        n, d = plane[:3], plane[3]
        n = _unit(n)
        height = -(n @ com + d)  # the COM is inside: n.c + d < 0
        if height >= best_h:
            continue
        on = V[np.abs(V @ n + d) < 1e-6 + 1e-4 * np.ptp(V)]
        e1 = _unit(np.cross(n, [1.0, 0, 0]) if abs(n[0]) < 0.9 else np.cross(n, [0, 1.0, 0]))
        e2 = np.cross(n, e1)
        if len(on) >= 3 and _in_polygon(on @ np.c_[e1, e2], com @ np.c_[e1, e2]):
            best, best_h = n, height
    if best is None:
        raise InputError("frame alignment: no stable resting facet found")
    return best


def class_frame(
    V: Float,
    F: NDArray[np.int64],
    class_name: str,
    keypoints: Mapping[str, Float],
    com: Float | None = None,
) -> Float:
    """``T_obj_in`` (4, 4) float64 for a closed mesh (V, F) of ``class_name`` (module doc).

    ``com``: the centre of mass in the same coordinates (default: that of uniform density).
    """
    V = np.asarray(V, dtype=np.float64)
    if com is None:
        vol, first, _ = mg.mesh_moments(V, F)
        com = first / vol
    if class_name == "cup":
        z = _unit(keypoints["top"] - keypoints["bottom"])
        h = keypoints["handle"] - keypoints["bottom"]
        x = _unit(h - (h @ z) * z)
    else:
        z = -resting_normal(V, com)
        c = V - V.mean(0)
        _, _, Wt = np.linalg.svd(c - np.outer(c @ z, z), full_matrices=False)
        x = _unit(Wt[0] - (Wt[0] @ z) * z)
        if x @ (keypoints["handle_end"] - keypoints["handle_start"]) < 0:
            x = -x
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: object axes in input coordinates
    Vo = V @ R.T
    if class_name == "cup":
        origin = np.array([*(R @ keypoints["bottom"])[:2], Vo[:, 2].min()])
    else:
        lo, hi = Vo.min(0), Vo.max(0)
        origin = np.array([*(0.5 * (lo + hi))[:2], lo[2]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -origin
    return T


def rpy_of(R: Float) -> Float:
    """Roll, pitch, yaw (radians) with ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1 - 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put it all in yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return np.array([roll, pitch, yaw])
