"""Ground-truth keypoints from the simulator: the oracle.

Stands in for detection where the experiment is about grasping, not perception. It is a
:class:`~taskgrasp_core.protocols.GroundTruthKeypoints` provider, the one named route by which
the observation's ground truth reaches planning; a detector (the stacked hourglass) gets the
views and the class's keypoint schema only.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from taskgrasp_core.errors import InputError
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import Keypoints3D, KeypointSchema
from taskgrasp_core.validation import UINT32_MAX, Range, checked


class OracleKeypoints:
    """Returns the simulator's keypoints, optionally perturbed by isotropic Gaussian noise.

    Args:
        noise_std_m: standard deviation of the noise added to each coordinate (0: exact),
            for studying how keypoint error propagates into grasps.
        seed: seed of the noise.
    """

    @checked("keypoints")
    def __init__(
        self,
        *,
        noise_std_m: Annotated[float, Range(0.0, 0.1)] = 0.0,
        seed: Annotated[int, Range(0, UINT32_MAX)] = 0,
    ) -> None:
        self.noise_std_m = noise_std_m
        self._rng = np.random.default_rng(seed)

    def from_truth(self, truth: Keypoints3D, schema: KeypointSchema) -> Keypoints3D:
        """The ground truth of the schema's keypoints, perturbed by ``noise_std_m``."""
        if truth.names != schema.names:
            raise InputError(
                f"keypoints: the ground truth has keypoints {list(truth.names)}, the class "
                f"{schema.class_name} expects {list(schema.names)}"
            )
        noise = self._rng.normal(0.0, self.noise_std_m, truth.positions_world.shape)
        return Keypoints3D(
            truth.names, truth.positions_world + noise, truth.links, truth.confidence
        )


@hookimpl
def taskgrasp_register_keypoint_detectors() -> dict[str, type]:
    """The simulator oracle, as ``keypoints: {name: oracle}``."""
    return {"oracle": OracleKeypoints}
