"""Frame and quaternion conventions, written once in taskgrasp_core.geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgrasp_core.errors import InputError
from taskgrasp_core.geometry import (
    as_pose,
    invert,
    look_at,
    make_pose,
    matrix_from_quat_wxyz,
    matrix_from_quat_xyzw,
    quat_wxyz_from_matrix,
    quat_xyzw_from_matrix,
    rotation_about,
    rotation_angle_rad,
    transform_points,
)


def _random_rotations(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rotation_about(rng.normal(size=3), rng.uniform(-math.pi, math.pi)) for _ in range(n)]


def test_quaternion_round_trips_in_both_orders():
    for R in [*_random_rotations(50), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]:
        q = quat_wxyz_from_matrix(R)
        assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        assert np.allclose(matrix_from_quat_wxyz(q), R, atol=1e-9)
        assert np.allclose(matrix_from_quat_xyzw(quat_xyzw_from_matrix(R)), R, atol=1e-9)
        assert np.allclose(quat_xyzw_from_matrix(R), np.roll(q, -1))


def test_known_quaternion():
    # 90 degrees about z: (w, x, y, z) = (cos 45, 0, 0, sin 45)
    q = quat_wxyz_from_matrix(rotation_about((0, 0, 1), math.pi / 2))
    assert np.allclose(q, [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])


def test_pose_composition_and_inverse():
    T_a_b = make_pose(rotation_about((1, 2, 3), 0.7), (0.1, -0.2, 0.3))
    p_b = np.array([[0.5, 0.0, -0.1]])
    p_a = transform_points(T_a_b, p_b)
    assert np.allclose(transform_points(invert(T_a_b), p_a), p_b)
    assert np.allclose(invert(T_a_b) @ T_a_b, np.eye(4))
    assert rotation_angle_rad(T_a_b, T_a_b @ make_pose(rotation_about((0, 1, 0), 0.3))) == (
        pytest.approx(0.3)
    )


def test_look_at_uses_opencv_axes():
    T = look_at((1.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    z = T[:3, 2]
    assert np.allclose(z, np.array([-1.0, 0.0, -1.0]) / math.sqrt(2))  # optical axis to target
    assert T[:3, 1] @ np.array([0.0, 0.0, 1.0]) < 0  # image y points down in the world
    with pytest.raises(InputError, match="parallel to the up vector"):
        look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def test_as_pose_rejects_bad_matrices():
    with pytest.raises(InputError, match=r"T: expected a 4x4 pose, got .* \(3, 3\)"):
        as_pose(np.eye(3), "T")
    bad = np.eye(4)
    bad[0, 0] = -1.0  # reflection
    with pytest.raises(InputError, match="not a proper rotation"):
        as_pose(bad, "T")
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        as_pose(bad, "T")
