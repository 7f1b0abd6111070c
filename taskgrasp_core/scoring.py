"""Grasp scoring: the weighted sum of criteria, eq. 2, and the context criteria read."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.types import Grasp, GripperSpec, Keypoints3D, ScoredGrasp, SurfaceCloud

Criterion = Callable[[Grasp, "ScoringContext"], float | None]
GraspFilter = Callable[[Grasp, "ScoringContext"], bool]


@dataclass(frozen=True)
class ScoringContext:
    """What criteria and filters may read about the trial.

    Attributes:
        cloud: the fused object surface.
        gripper: geometry of the gripper in use.
        support_z_m: height of the plane the object rests on (table/tray floor).
        task: task name (``handover``, ``tool_use``, ``pour``).
        object_class: class of the target object.
        keypoints: the detected skeleton.
        point_scores: (N,) task score T_i per cloud point, or None without a task model.
    """

    cloud: SurfaceCloud
    gripper: GripperSpec
    support_z_m: float
    task: str
    object_class: str
    keypoints: Keypoints3D | None = None
    point_scores: NDArray[np.float64] | None = None

    @cached_property
    def tree(self) -> cKDTree:
        """KD-tree over the cloud points (built once per trial)."""
        return cKDTree(self.cloud.points_world)

    @cached_property
    def max_uncertainty(self) -> float:
        """Largest fused uncertainty c in the cloud (0 for an empty cloud)."""
        c = self.cloud.uncertainty
        return float(c.max()) if len(c) else 0.0

    def nearest(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index of the nearest cloud point to each of ``points`` (k, 3)."""
        _, idx = self.tree.query(points)
        return np.asarray(idx, dtype=np.int64).reshape(-1)


def normalised_weights(
    weights: Mapping[str, float], key: str = "constraints.weights"
) -> dict[str, float]:
    """Weights scaled to sum 1 (eq. 2); zero weights dropped. Negative or all-zero -> error."""
    for name, w in weights.items():
        if not (isinstance(w, int | float) and math.isfinite(w)) or w < 0:
            raise ConfigError(f"{key}.{name}: weight must be a finite number >= 0, got {w!r}")
    total = float(sum(weights.values()))
    if total <= 0:
        raise ConfigError(f"{key}: at least one weight must be positive, got {dict(weights)}")
    return {n: float(w) / total for n, w in weights.items() if w > 0}


@dataclass(frozen=True)
class Scorer:
    """P(S | x, g) = sum_i w_i P_i with sum w_i = 1 (eq. 2).

    ``criteria`` maps names to criteria; ``weights`` (already normalised) says which take part.
    Criteria without weight are still evaluated and reported, so result.json shows every term.
    A criterion returning None (e.g. no task model) contributes 0 and is reported as null.
    """

    criteria: Mapping[str, Criterion]
    weights: Mapping[str, float]
    context: ScoringContext

    def __call__(self, grasp: Grasp) -> ScoredGrasp:
        terms: dict[str, float | None] = {}
        total = 0.0
        for name, crit in self.criteria.items():
            value = crit(grasp, self.context)
            terms[name] = None if value is None else float(value)
            if value is not None:
                total += self.weights.get(name, 0.0) * float(value)  # eq. 2
        return ScoredGrasp(grasp, terms, total)
