"""The paper's equations, checked against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.scoring import normalised_weights
from taskgrasp_core.sensor import (
    DepthNoiseModel,
    apply_depth_noise,
    depth_rms_error_mm,
    depth_variance_m2,
    depth_variance_of_image,
    incidence_error_mm,
)
from taskgrasp_core.types import CameraIntrinsics
from taskgrasp_plugins.constraints.criteria import contact_angle_probability, surface_probability


def test_focal_length_eq8():
    # f = 0.5 * 1280 / tan(32.5 deg) = 640 / 0.637070 = 1004.60 px
    assert DepthNoiseModel().focal_px == pytest.approx(1004.60, abs=0.01)
    intr = CameraIntrinsics.from_hfov(1280, 720, math.radians(65))
    assert intr.fx_px == pytest.approx(1004.60, abs=0.01)


def test_depth_rms_error_eq7():
    # d = 500 mm: 0.08 * 500^2 / (55 * 1004.60) = 0.36197 mm
    assert depth_rms_error_mm(np.array(500.0), DepthNoiseModel()) == pytest.approx(0.36197, 1e-4)


def test_incidence_error_eq9():
    assert incidence_error_mm(np.array(0.0)) == 0.0
    # theta = pi/4: (pi/4) / (pi/4)^2 = 4/pi
    assert incidence_error_mm(np.array(math.pi / 4)) == pytest.approx(4 / math.pi)


def test_variance_combination_choices():
    d, th = np.array(0.5), np.array(math.pi / 4)
    e1, e2 = 0.36197, 4 / math.pi
    sq = depth_variance_m2(d, th, DepthNoiseModel(combine="sum_of_squares"))
    lin = depth_variance_m2(d, th, DepthNoiseModel(combine="sum_of_errors"))
    assert sq == pytest.approx((e1**2 + e2**2) * 1e-6, rel=1e-4)
    assert lin == pytest.approx((e1 + e2) ** 2 * 1e-6, rel=1e-4)
    with pytest.raises(ConfigError, match="sim.depth_noise.combine"):
        DepthNoiseModel(combine="max")  # type: ignore[arg-type]


def test_noise_on_a_fronto_parallel_plane_has_the_model_std():
    depth = np.full((64, 64), 0.5)
    rng = np.random.default_rng(0)
    ideal = DepthNoiseModel(variance_from="ideal")
    noisy, var = apply_depth_noise(depth, 100.0, 100.0, 31.5, 31.5, ideal, rng)
    # On the optical axis the incidence angle is ~0, so only eq. 7 remains.
    assert np.sqrt(var[31:33, 31:33]) == pytest.approx(0.36197e-3, rel=1e-2)
    # Off axis, eq. 9 adds variance; the drawn noise follows the reported variance.
    inner = (slice(2, -2), slice(2, -2))
    assert np.all(np.sqrt(var[inner]) >= 0.36197e-3 * 0.999)
    assert (noisy - depth)[inner].std() == pytest.approx(np.sqrt(var[inner].mean()), rel=0.05)


def test_the_default_variance_is_evaluated_on_the_measured_depth():
    # A plane 0.5 m away seen at 600 px focal length (pixels 0.8 mm apart, as the rig's).
    depth = np.full((64, 64), 0.5)
    args = (600.0, 600.0, 31.5, 31.5)
    model, ideal = DepthNoiseModel(), DepthNoiseModel(variance_from="ideal")
    assert model.variance_from == "measured"
    noisy, var = apply_depth_noise(depth, *args, model, np.random.default_rng(0))
    noisy_i, var_ideal = apply_depth_noise(depth, *args, ideal, np.random.default_rng(0))
    # The same noise is drawn; only where the variance is evaluated differs.
    assert np.array_equal(noisy, noisy_i)
    want = depth_variance_of_image(noisy, *args, model)
    assert np.allclose(var[noisy > 0], want[noisy > 0])
    # Normals estimated from the noisy depth tilt away from the ray, so eq. 9 adds variance
    # the ideal plane does not have (about twice as much here).
    inner = (slice(2, -2), slice(2, -2))
    assert var[inner].mean() > 1.5 * var_ideal[inner].mean()


def test_contact_angle_eq3():
    theta = math.radians(60)
    # Perfectly opposed contacts score 1; 10 deg off scores 1 - (2/60)*10 = 2/3.
    assert contact_angle_probability(np.array([math.pi, math.pi]), theta) == pytest.approx(1.0)
    alphas = np.array([math.pi, math.pi - math.radians(10)])
    assert contact_angle_probability(alphas, theta) == pytest.approx((1 + 2 / 3) / 2)
    # One contact outside the cone (>= theta/2 off) zeroes the product of z_i.
    alphas = np.array([math.pi, math.pi - math.radians(31)])
    assert contact_angle_probability(alphas, theta) == 0.0


def test_surface_probability_eq4():
    c = np.array([0.0, 1e-6])
    u = np.array([0.0, 0.1])
    # (1 - 0)(1 - 0) * (1 - 0.25)(1 - 0.3) = 0.525
    assert surface_probability(c, u, 4e-6) == pytest.approx(0.525)
    assert surface_probability(np.array([4e-6, 0.0]), np.zeros(2), 4e-6) == 0.0


def test_weights_eq2_sum_to_one():
    w = normalised_weights({"contact_angle": 2.0, "surface_quality": 1.0, "task": 0.0})
    assert w == pytest.approx({"contact_angle": 2 / 3, "surface_quality": 1 / 3})
    with pytest.raises(ConfigError, match=r"constraints.weights.task: weight must be"):
        normalised_weights({"task": -1.0})
    with pytest.raises(ConfigError, match="at least one weight"):
        normalised_weights({"task": 0.0})
