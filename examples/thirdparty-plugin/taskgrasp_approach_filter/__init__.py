"""A grasp-candidate filter shipped as its own package.

Select it with a Hydra override, e.g.::

    taskgrasp '+sampling.filters.approach_cone={max_angle_deg: 30}'

Candidates whose approach deviates from straight down by more than 45 degrees are dropped.
"""

from __future__ import annotations

import math

import numpy as np

from taskgrasp_core import hookimpl
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import Grasp


class ApproachCone:
    """Keeps grasps whose approach axis lies within ``max_angle_deg`` of world down."""

    def __init__(self, *, max_angle_deg: float = 45.0) -> None:
        self.cos_min = math.cos(math.radians(max_angle_deg))

    def __call__(self, grasp: Grasp, context: ScoringContext) -> bool:
        approach = grasp.T_world_gripper[:3, 2]
        return bool(np.dot(approach, (0.0, 0.0, -1.0)) >= self.cos_min)


@hookimpl
def taskgrasp_register_grasp_filters() -> dict[str, type]:
    """Register the filter under the name used in ``sampling.filters``."""
    return {"approach_cone": ApproachCone}
