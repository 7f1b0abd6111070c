"""RealSense D415-like depth noise model (paper, Section IV-A, eqs. 7-9).

Both simulator backends render ideal depth and pass it through :func:`apply_depth_noise`, so the
two engines see the same sensor; fusion plugins use :func:`depth_variance_m2` for sigma^2_sens.

Choice (the paper is silent): sigma^2_sens is the sum of the *squared* errors,
``(E_drms^2 + E_theta^2)``, i.e. the two error sources are treated as independent standard
deviations whose variances add. ``combine="sum_of_errors"`` gives the literal reading,
``sigma_sens = E_drms + E_theta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.validation import Range, check_fields

Float = NDArray[np.float64]


@dataclass(frozen=True)
class DepthNoiseModel:
    """Parameters of the depth noise model.

    Attributes:
        x_res_px: horizontal resolution used in eq. 8 (1280 for the D415).
        hfov_deg: horizontal field of view used in eq. 8 (65 for the D415).
        subpixel: the 0.08 subpixel disparity accuracy of eq. 7.
        baseline_mm: the 55 mm stereo baseline of eq. 7.
        max_incidence_deg: pixels seen at a steeper angle than this return no depth; eq. 9
            diverges at 90 degrees.
        combine: how the two errors form sigma^2_sens (see module docstring).
        enabled: False renders ideal depth (variance still reported).
        variance_from: where the reported variance is evaluated: ``measured`` (default) on
            the noisy depth and the incidence angles estimated from it, as a real camera's
            pipeline must (and as a capture without depth-std images is treated); ``ideal``
            on the noise-free render (the simulator's truth; an ablation).
    """

    x_res_px: Annotated[int, Range(16, 8192)] = 1280
    hfov_deg: Annotated[float, Range(0.0, 180.0, low_open=True, high_open=True)] = 65.0
    subpixel: Annotated[float, Range(0.0, 10.0)] = 0.08
    baseline_mm: Annotated[float, Range(0.0, 1000.0, low_open=True)] = 55.0
    # eq. 9 diverges at 90 degrees.
    max_incidence_deg: Annotated[float, Range(0.0, 90.0, low_open=True, high_open=True)] = 80.0
    combine: Literal["sum_of_squares", "sum_of_errors"] = "sum_of_squares"
    enabled: bool = True
    variance_from: Literal["measured", "ideal"] = "measured"

    def __post_init__(self) -> None:
        # The simulators build this from their ``depth_noise`` setting.
        check_fields(self, "sim.depth_noise")

    @property
    def focal_px(self) -> float:
        """eq. 8: f = 0.5 X_res / tan(HFOV / 2)."""
        return 0.5 * self.x_res_px / math.tan(math.radians(self.hfov_deg) / 2.0)


def depth_rms_error_mm(depth_mm: Float, model: DepthNoiseModel) -> Float:
    """eq. 7: E_drms = 0.08 d^2 / (55 f), d in mm, result in mm."""
    d = np.asarray(depth_mm, dtype=np.float64)
    return model.subpixel * d**2 / (model.baseline_mm * model.focal_px)  # eq. 7


def incidence_error_mm(theta_rad: Float) -> Float:
    """eq. 9: E_theta = theta / (pi/2 - theta)^2, theta in [0, pi/2), result in mm."""
    t = np.asarray(theta_rad, dtype=np.float64)
    return t / (np.pi / 2.0 - t) ** 2  # eq. 9


def depth_variance_m2(depth_m: Float, theta_rad: Float, model: DepthNoiseModel) -> Float:
    """sigma^2_sens in m^2 per pixel from depth (m) and incidence angle (rad)."""
    e_d = depth_rms_error_mm(np.asarray(depth_m) * 1000.0, model)
    theta = np.clip(np.asarray(theta_rad, dtype=np.float64), 0.0, np.pi / 2 - 1e-3)
    e_t = incidence_error_mm(theta)
    var_mm2 = e_d**2 + e_t**2 if model.combine == "sum_of_squares" else (e_d + e_t) ** 2
    return var_mm2 * 1e-6


def incidence_angles(depth_m: Float, fx: float, fy: float, cx: float, cy: float) -> Float:
    """Angle between each pixel's camera ray and the surface normal estimated from depth.

    Normals come from central differences of the back-projected depth image; pixels without
    depth or without a valid neighbourhood get pi/2 (treated as grazing).
    """
    d = np.asarray(depth_m, dtype=np.float64)
    h, w = d.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    X = np.stack([(u - cx) / fx * d, (v - cy) / fy * d, d], axis=-1)
    dx = np.zeros_like(X)
    dy = np.zeros_like(X)
    dx[:, 1:-1] = X[:, 2:] - X[:, :-2]
    dy[1:-1, :] = X[2:, :] - X[:-2, :]
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=-1)
    ray = X / np.maximum(np.linalg.norm(X, axis=-1, keepdims=True), 1e-12)
    cos = np.abs(np.sum(n * ray, axis=-1)) / np.maximum(norm, 1e-12)
    theta = np.arccos(np.clip(cos, 0.0, 1.0))
    valid = (d > 0) & (norm > 0)
    valid[:, 1:-1] &= (d[:, 2:] > 0) & (d[:, :-2] > 0)
    valid[1:-1, :] &= (d[2:, :] > 0) & (d[:-2, :] > 0)
    valid[[0, -1], :] = False
    valid[:, [0, -1]] = False
    return np.where(valid, theta, np.pi / 2)


def apply_depth_noise(
    depth_m: Float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    model: DepthNoiseModel,
    rng: np.random.Generator,
) -> tuple[Float, Float]:
    """Noisy depth and its per-pixel variance (m^2) from an ideal depth image (m).

    Pixels whose incidence angle exceeds ``model.max_incidence_deg`` return 0 depth, as a
    stereo camera loses grazing surfaces. The noise is drawn with the variance of the ideal
    depth (eqs. 7-9, the sensor's physics); the variance returned is evaluated where
    ``model.variance_from`` says: on the measured (noisy) depth by default, so fusion sees what
    a real camera's pipeline could compute, or on the ideal depth. Returns
    ``(depth_m, depth_var_m2)``, both (H, W) float64, with variance 0 where depth is 0.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    var = depth_variance_of_image(d, fx, fy, cx, cy, model)
    theta = incidence_angles(d, fx, fy, cx, cy)
    keep = (d > 0) & (theta < math.radians(model.max_incidence_deg))
    keep |= (d > 0) & (theta >= np.pi / 2 - 1e-9)  # edge pixels keep their depth
    out = np.where(keep, d, 0.0)
    if model.enabled:
        out = np.where(keep, out + rng.standard_normal(d.shape) * np.sqrt(var), 0.0)
    if model.variance_from == "measured":
        var = depth_variance_of_image(out, fx, fy, cx, cy, model)
    return out, np.where(keep, var, 0.0)


def depth_variance_of_image(
    d: Float, fx: float, fy: float, cx: float, cy: float, model: DepthNoiseModel
) -> Float:
    """sigma^2_sens (m^2) of every pixel of the depth image ``d`` (m; 0 = no return), eqs. 7-9
    with incidence angles estimated from ``d`` itself (:func:`incidence_angles`).

    Pixels with depth but no valid neighbourhood (theta = pi/2 by convention) get the variance
    of a 60-degree view, since their angle is unknown; the result is (H, W) float64 and is not
    zeroed where ``d`` is 0 (callers mask it).
    """
    d = np.asarray(d, dtype=np.float64)
    theta = incidence_angles(d, fx, fy, cx, cy)
    var = depth_variance_m2(d, theta, model)
    edge = (d > 0) & (theta >= np.pi / 2 - 1e-9)
    return np.where(edge, depth_variance_m2(d, np.full_like(d, math.radians(60.0)), model), var)
