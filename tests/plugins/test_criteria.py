"""P2's c_max choices, on a cloud whose uncertainty is set by hand."""

from __future__ import annotations

import numpy as np
import pytest

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import Grasp, SurfaceCloud
from taskgrasp_plugins.constraints.criteria import SurfaceQuality
from taskgrasp_plugins.grippers.panda_spec import panda_grasp, panda_gripper_spec


def _setup(c: np.ndarray) -> tuple[Grasp, ScoringContext]:
    pts = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.1, 0.0]])
    nrm = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    cloud = SurfaceCloud(pts, nrm, c, np.zeros(3))
    grasp = panda_grasp(np.eye(4), 0.03, pts[:2], nrm[:2], -nrm[:2])
    return grasp, ScoringContext(cloud, panda_gripper_spec(), 0.0, "handover", "box")


def test_c_max_defaults_to_the_cloud_maximum():
    grasp, ctx = _setup(np.array([1e-6, 2e-6, 4e-6]))
    # (1 - 1/4)(1 - 2/4) with u = 0
    assert SurfaceQuality()(grasp, ctx) == pytest.approx(0.75 * 0.5)


def test_fixed_c_max_zeroes_contacts_above_it():
    grasp, ctx = _setup(np.array([1e-6, 2e-6, 4e-6]))
    assert SurfaceQuality(c_max_m2=1.5e-6)(grasp, ctx) == 0.0
    assert SurfaceQuality(c_max_m2=4e-6)(grasp, ctx) == pytest.approx(0.75 * 0.5)


def test_no_uncertainty_gives_factor_one():
    grasp, ctx = _setup(np.zeros(3))
    assert SurfaceQuality()(grasp, ctx) == pytest.approx(1.0)


def test_bad_c_max():
    with pytest.raises(
        ConfigError,
        match=r"^constraints\.criteria\.surface_quality\.c_max_m2: expected a finite number in "
        r"\(0, 1\] or null, got 0\.0",
    ):
        SurfaceQuality(c_max_m2=0.0)


def _bar_cloud(length: float = 0.2) -> SurfaceCloud:
    """Points along a bar on the x axis from 0 to ``length`` (centroid at length / 2)."""
    x = np.linspace(0.0, length, 101)
    pts = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    nrm = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    return SurfaceCloud(pts, nrm, np.zeros(len(x)), np.zeros(len(x)))


def _pinch_at(x: float, normals_y: float = 1.0) -> Grasp:
    pts = np.array([[x, -0.01, 0.0], [x, 0.01, 0.0]])
    nrm = np.array([[0.0, -normals_y, np.sqrt(1 - normals_y**2)], [0.0, normals_y, 0.0]])
    return panda_grasp(np.eye(4), 0.02, pts, nrm, np.array([[0.0, 1.0, 0], [0.0, -1.0, 0]]))


def test_centre_of_mass_scores_the_lever_arm_relative_to_the_length():
    from taskgrasp_plugins.constraints.criteria import CentreOfMass

    ctx = ScoringContext(_bar_cloud(0.2), panda_gripper_spec(), 0.0, "handover", "box")
    crit = CentreOfMass()  # 0 at half the length from the centroid
    assert crit(_pinch_at(0.1), ctx) == pytest.approx(1.0)
    assert crit(_pinch_at(0.15), ctx) == pytest.approx(0.5)
    assert crit(_pinch_at(0.2), ctx) == pytest.approx(0.0)
    # Scale-free: the same grasp positions on a bar twice as long score the same.
    long = ScoringContext(_bar_cloud(0.4), panda_gripper_spec(), 0.0, "handover", "box")
    assert crit(_pinch_at(0.3), long) == pytest.approx(0.5)
    with pytest.raises(ConfigError, match="constraints.criteria.centre_of_mass.reach"):
        CentreOfMass(reach=0.0)


def test_friction_cone_rejects_a_contact_outside_the_cone():
    from taskgrasp_plugins.constraints.criteria import FrictionCone

    ctx = ScoringContext(_bar_cloud(), panda_gripper_spec(), 0.0, "handover", "box")
    assert FrictionCone()(_pinch_at(0.1), ctx)  # both normals against the fingers
    # One normal 45 degrees off the pressing direction: outside the 70-degree cone.
    assert not FrictionCone()(_pinch_at(0.1, normals_y=np.cos(np.radians(45))), ctx)
    assert FrictionCone(cone_angle_deg=100.0)(_pinch_at(0.1, np.cos(np.radians(45))), ctx)
