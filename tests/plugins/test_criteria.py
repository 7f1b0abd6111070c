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
