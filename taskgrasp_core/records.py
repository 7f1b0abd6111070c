"""The record of one trial: what every stage produced, for observers to turn into files.

It lives apart from :mod:`taskgrasp_core.pipeline` so that the hook specs (which hand it to
observers) do not point up at the orchestrator.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from taskgrasp_core.config import TrialSettings
from taskgrasp_core.types import (
    CameraSpec,
    ExecutionResult,
    GripperSpec,
    Keypoints3D,
    ObjectModel,
    Observation,
    RGBDView,
    SceneState,
    ScoredGrasp,
    SurfaceCloud,
    TaskScores,
)

# Where the skeleton a trial planned with came from (result.json ``keypoints_source``).
KEYPOINTS_FROM_DETECTOR = "detector"
KEYPOINTS_FROM_TRUTH = "ground_truth"


@dataclass
class TrialRecord:
    """Everything one trial produced; observers turn it into files.

    Fields stay None (or empty) when the trial ended before the stage that fills them.
    ``judgements`` maps each task judged (the trial's own and every other task of the class)
    to the judge's verdict, so one executed grasp answers for several tasks; ``contacts_from``
    says what the verdicts read: ``"engine"`` (the finger contacts the engine reported at the
    end) or ``"none"`` (it reported none: every verdict is "no contact at the end").
    """

    settings: TrialSettings
    status: str = "running"  # "ok" | "planned" (no executor) | "no_grasp" | "error"
    error: str | None = None
    error_stage: str | None = None
    config_error: bool = False  # the failure was a bad config value (the user's to fix)
    object: ObjectModel | None = None
    scale: float = 1.0
    T_world_obj_initial: np.ndarray | None = None
    scene: SceneState | None = None
    observation: Observation | None = None
    cloud: SurfaceCloud | None = None
    keypoints: Keypoints3D | None = None
    keypoints_source: str | None = None
    task_scores: TaskScores | None = None
    task_scores_note: str | None = None  # why there are none, when a model was not required
    criterion_symbols: Mapping[str, str] = field(default_factory=dict)
    candidates: tuple[ScoredGrasp, ...] = ()
    best: ScoredGrasp | None = None
    n_seeds: int = 0
    n_closed: int = 0
    rejected: dict[str, int] = field(default_factory=dict)  # by the hand's or a filter's name
    n_refined: int = 0
    gripper: GripperSpec | None = None
    execution: ExecutionResult | None = None
    suitability: Any = None
    judgements: dict[str, Any] = field(default_factory=dict)
    contacts_from: str | None = None
    overview_camera: CameraSpec | None = None
    overview_before: np.ndarray | None = None
    overview_after: np.ndarray | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    gripper_spec: GripperSpec | None = None  # the planning gripper's geometry (grasp.json)
    realism: dict[str, Any] = field(default_factory=dict)  # what the realism knobs changed
    # Observers that raised, each with its error (filled after the trial by notify_observers).
    observer_failures: dict[str, str] = field(default_factory=dict)

    @property
    def views(self) -> tuple[RGBDView, ...]:
        """The observed views (empty before the scene was observed)."""
        return () if self.observation is None else self.observation.views

    @property
    def keypoints_truth(self) -> Keypoints3D | None:
        """The source's ground-truth skeleton, where it has one."""
        return None if self.observation is None else self.observation.keypoints_truth
