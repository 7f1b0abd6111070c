"""The object's initial pose in the tray: inside the walls, the old pose wherever it fitted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgrasp_core.config import unpack
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.geometry import make_pose, rot_z
from taskgrasp_core.pipeline import TRAY_WALL_CLEARANCE_M, initial_object_pose
from taskgrasp_plugins.objects import library


def _inner_clearance(obj, T, layout) -> float:
    """Smallest distance (m) from the object's footprint to a tray wall's inner face."""
    V = obj.vertices_obj @ T[:3, :3].T + T[:3, 3]
    cx, cy = layout.tray_center_xy_m
    half = 0.5 * np.asarray(layout.tray_size_m) - layout.tray_wall_thickness_m
    lo, hi = V[:, :2].min(axis=0), V[:, :2].max(axis=0)
    return float(min(lo[0] - (cx - half[0]), cx + half[0] - hi[0],
                     lo[1] - (cy - half[1]), cy + half[1] - hi[1]))  # fmt: skip


def _old_pose(obj, settings, rng) -> np.ndarray:
    """The placement before the wall check: one draw of yaw and jitter, footprint centred."""
    o = settings.object
    R = rot_z(math.radians(rng.uniform(*o.yaw_range_deg)))
    V = obj.vertices_obj @ R.T
    jitter = rng.uniform(-o.xy_jitter_m, o.xy_jitter_m, size=2)
    centre = 0.5 * (V[:, :2].min(axis=0) + V[:, :2].max(axis=0))
    cx, cy = settings.layout.tray_center_xy_m
    z = settings.layout.support_z_m - float(V[:, 2].min()) + 0.002
    return make_pose(R, (cx + jitter[0] - centre[0], cy + jitter[1] - centre[1], z))


def test_the_largest_dustpan_lies_inside_the_walls_for_every_seed(compose):
    settings = unpack(compose("object=dustpan", "object.instance=canonical_1"))
    obj = library.make_dustpan(instance="canonical_1")  # 340 x 290 mm in a 480 x 380 mm tray
    old_on_wall = 0
    for seed in range(40):
        T = initial_object_pose(obj, settings, np.random.default_rng(seed))
        assert _inner_clearance(obj, T, settings.layout) >= TRAY_WALL_CLEARANCE_M - 1e-9
        T_old = _old_pose(obj, settings, np.random.default_rng(seed))
        old_on_wall += _inner_clearance(obj, T_old, settings.layout) < 0.0
    assert old_on_wall >= 10  # the check matters: the old draw put many across a wall


def test_an_object_that_fits_gets_the_pose_it_always_got(compose):
    settings = unpack(compose("object=cup"))
    obj = library.make_cup()
    for seed in range(10):
        new = initial_object_pose(obj, settings, np.random.default_rng(seed))
        old = _old_pose(obj, settings, np.random.default_rng(seed))
        np.testing.assert_array_equal(new, old)


def test_an_object_too_large_for_the_tray_is_a_config_error(compose):
    settings = unpack(compose("object=dustpan", "layout.tray_size_m=[0.3,0.3]"))
    obj = library.make_dustpan()
    with pytest.raises(ConfigError, match=r"does not fit inside the tray.*layout\.tray_size_m"):
        initial_object_pose(obj, settings, np.random.default_rng(0))
