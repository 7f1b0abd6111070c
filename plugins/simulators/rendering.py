"""The render -> sensor noise -> view loop, once for every engine.

A backend supplies only its engine's ideal render of one camera: colour, noise-free depth
along the optical axis (0 = no return) and the object mask. The depth then goes through the
shared sensor model (:func:`taskgrasp_core.sensor.apply_depth_noise`) with the trial's
generator, camera after camera in the order asked, so the same seed gives the same noisy
views in each engine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.sensor import DepthNoiseModel, apply_depth_noise
from taskgrasp_core.types import CameraSpec, RGBDView

IdealRender = tuple[NDArray[np.uint8], NDArray[np.float64], NDArray[np.bool_]]


def render_views(
    cameras: Sequence[CameraSpec],
    render_ideal: Callable[[CameraSpec], IdealRender],
    noise: DepthNoiseModel,
    rng: np.random.Generator,
) -> tuple[RGBDView, ...]:
    """One :class:`RGBDView` per camera: ``render_ideal(cam)``'s depth through the noise model."""
    views = []
    for cam in cameras:
        rgb, depth_m, mask = render_ideal(cam)
        k = cam.intrinsics
        noisy_m, var_m2 = apply_depth_noise(depth_m, k.fx_px, k.fy_px, k.cx_px, k.cy_px, noise, rng)
        views.append(RGBDView(cam, rgb, noisy_m, mask, var_m2))
    return tuple(views)
