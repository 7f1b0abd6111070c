"""Ground-truth keypoints from the simulator: the oracle detector.

Stands in for detection where the experiment is about grasping, not perception; the stacked
hourglass detector replaces it through the same hook.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import Keypoints3D, ObjectModel, RGBDView


class OracleKeypoints:
    """Returns the simulator's keypoints, optionally perturbed by isotropic Gaussian noise.

    Args:
        noise_std_m: standard deviation of the noise added to each coordinate (0: exact),
            for studying how keypoint error propagates into grasps.
        seed: seed of the noise.
    """

    def __init__(self, *, noise_std_m: float = 0.0, seed: int = 0) -> None:
        if noise_std_m < 0:
            raise ConfigError(f"keypoints.noise_std_m: must be >= 0, got {noise_std_m}")
        self.noise_std_m = noise_std_m
        self._rng = np.random.default_rng(seed)

    def detect(
        self, views: Sequence[RGBDView], obj: ObjectModel, truth: Keypoints3D | None
    ) -> Keypoints3D:
        """The ground truth, perturbed by ``noise_std_m``."""
        if truth is None:
            raise InputError(
                "keypoints: the oracle detector needs ground truth from a simulator; "
                "choose a learned detector for recorded data"
            )
        noise = self._rng.normal(0.0, self.noise_std_m, truth.positions_world.shape)
        return Keypoints3D(
            truth.names, truth.positions_world + noise, truth.links, truth.confidence
        )


@hookimpl
def taskgrasp_register_keypoint_detectors() -> dict[str, type]:
    """The simulator oracle, as ``keypoints: {name: oracle}``."""
    return {"oracle": OracleKeypoints}
