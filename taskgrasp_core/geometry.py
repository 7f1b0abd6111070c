"""Small rigid-body helpers used by the core and by plugins.

Conventions, written down once:

* Poses are 4x4 float64 homogeneous matrices named ``T_a_b``; they map points expressed in
  frame ``b`` into frame ``a``: ``p_a = T_a_b @ p_b``. Composition reads left to right:
  ``T_a_c = T_a_b @ T_b_c``.
* Cameras use the OpenCV convention: x right, y down, z forward along the optical axis.
* Quaternions never cross a public boundary; simulator adapters convert with the helpers here,
  which name their order (``wxyz`` for MuJoCo, ``xyzw`` for PyBullet).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from taskgrasp_core.errors import InputError

Float = NDArray[np.float64]


def as_pose(T: ArrayLike, name: str = "pose") -> Float:
    """Return ``T`` as a validated 4x4 float64 rigid transform.

    Raises :class:`InputError` when the shape is not (4, 4), the last row is not (0, 0, 0, 1),
    the rotation part is not orthonormal with determinant +1 (tolerance 1e-6), or a value is
    not finite.
    """
    M = np.asarray(T, dtype=np.float64)
    if M.shape != (4, 4):
        raise InputError(f"{name}: expected a 4x4 pose, got an array of shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InputError(f"{name}: pose contains non-finite values")
    # np.allclose's tests (|a - b| <= atol + 1e-5 |b|) written out: every grasp candidate
    # passes through here, and allclose and det cost ten times more on a 4 x 4.
    if np.any(np.abs(M[3] - _LAST_ROW) > 1e-9 + 1e-5 * _LAST_ROW):
        raise InputError(f"{name}: last row must be (0, 0, 0, 1), got {M[3].tolist()}")
    R = M[:3, :3]
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if np.any(np.abs(R.T @ R - _EYE3) > 1e-6 + 1e-5 * _EYE3) or det < 0:
        raise InputError(f"{name}: rotation part is not a proper rotation matrix")
    return M


_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def make_pose(R: ArrayLike | None = None, t: ArrayLike | None = None) -> Float:
    """Build a 4x4 pose from a 3x3 rotation ``R`` (identity if None) and translation ``t``."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=np.float64)
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=np.float64)
    return T


def invert(T: ArrayLike) -> Float:
    """Inverse of a rigid transform, without a general matrix inverse."""
    M = np.asarray(T, dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = M[:3, :3].T
    out[:3, 3] = -M[:3, :3].T @ M[:3, 3]
    return out


def transform_points(T: ArrayLike, points: ArrayLike) -> Float:
    """Apply pose ``T`` (4x4) to ``points`` (N, 3); returns (N, 3) float64."""
    M = np.asarray(T, dtype=np.float64)
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return P @ M[:3, :3].T + M[:3, 3]


def rotation_about(axis: ArrayLike, angle_rad: float) -> Float:
    """Rodrigues rotation matrix about a (not necessarily unit) ``axis``."""
    a = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(a)
    if n < 1e-12:
        raise InputError("rotation axis has zero length")
    x, y, z = a / n
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1.0 - np.cos(angle_rad)) * (K @ K)


def rot_z(angle_rad: float) -> Float:
    """Rotation about the z axis."""
    return rotation_about((0.0, 0.0, 1.0), angle_rad)


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> Float:
    """Camera pose ``T_world_cam`` (OpenCV axes) at ``eye`` whose z axis points at ``target``."""
    e = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - e
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise InputError("look_at: viewing direction is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_pose(np.column_stack([x, y, z]), e)


def quat_wxyz_from_matrix(R: ArrayLike) -> Float:
    """Unit quaternion (w, x, y, z) of a rotation matrix, with w >= 0."""
    M = np.asarray(R, dtype=np.float64)[:3, :3]
    tr = np.trace(M)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = np.array(
            [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
        )
    elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
        s = np.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2]) * 2
        q = np.array(
            [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
        )
    elif M[1, 1] > M[2, 2]:
        s = np.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2]) * 2
        q = np.array(
            [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
        )
    else:
        s = np.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1]) * 2
        q = np.array(
            [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
        )
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_quat_wxyz(q: ArrayLike) -> Float:
    """Rotation matrix of a quaternion given as (w, x, y, z); need not be normalised."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_xyzw_from_matrix(R: ArrayLike) -> Float:
    """Unit quaternion (x, y, z, w) of a rotation matrix (PyBullet's order)."""
    w, x, y, z = quat_wxyz_from_matrix(R)
    return np.array([x, y, z, w])


def matrix_from_quat_xyzw(q: ArrayLike) -> Float:
    """Rotation matrix of a quaternion given as (x, y, z, w) (PyBullet's order)."""
    x, y, z, w = np.asarray(q, dtype=np.float64)
    return matrix_from_quat_wxyz((w, x, y, z))


def rotation_angle_rad(R_a: ArrayLike, R_b: ArrayLike) -> float:
    """Angle of the relative rotation between two rotation matrices, in [0, pi]."""
    R = np.asarray(R_a, dtype=np.float64)[:3, :3].T @ np.asarray(R_b, dtype=np.float64)[:3, :3]
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def column_median(values: ArrayLike) -> Float:
    """``np.median(values, axis=0)`` of a (k, d) array, to the last bit, at a fraction of its
    overhead (the closings take the median normal of every contact patch)."""
    v = np.sort(np.asarray(values, dtype=np.float64), axis=0)
    k = len(v)
    if k == 0:
        raise InputError("column_median: no values")
    m = k // 2
    return v[m] if k % 2 else (v[m - 1] + v[m]) / 2.0


def cross3(a: ArrayLike, b: ArrayLike) -> Float:
    """``np.cross`` of two 3-vectors, to the last bit (the same products and differences),
    without its overhead: every seed frame of the sampler takes one."""
    a0, a1, a2 = (float(v) for v in np.asarray(a, dtype=np.float64))
    b0, b1, b2 = (float(v) for v in np.asarray(b, dtype=np.float64))
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
