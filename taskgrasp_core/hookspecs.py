"""Every hook of taskgrasp, grouped by the stage of a trial it belongs to.

Two kinds of hooks:

* **Provider registration** (``taskgrasp_register_*``): each plugin returns a mapping from a
  name to a factory. The core merges the mappings of all plugins (a name registered twice is
  a :class:`~taskgrasp_core.errors.PluginError`), and the config picks one name per trial:
  ``fusion: {name: tsdf, voxel_size_m: 0.002}`` calls ``factory(voxel_size_m=0.002)``.
  Returning ``None`` means "registers nothing of this kind".
* **Contributors**: criteria and candidate filters are registered by name too, but every one
  the config activates takes part (criteria are weighted, filters all must pass); observers
  (:func:`taskgrasp_trial_finished`) are all called.

Hooks are always called with keyword arguments, so a spec can gain a parameter without breaking
implementations that do not take it. Factories receive the settings of their config group as
keyword arguments of plain Python types (never a ``DictConfig``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from taskgrasp_core.records import TrialRecord
    from taskgrasp_core.types import ObjectModel

PROJECT = "taskgrasp"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

Factory = Callable[..., Any]


# --- scene ---------------------------------------------------------------------------------


@hookspec
def taskgrasp_register_objects() -> Mapping[str, Factory] | None:
    """Register object classes: ``{class_name: factory}``.

    Called once when the registry is built. ``factory(instance=..., seed=..., **settings)``
    returns an :class:`~taskgrasp_core.types.ObjectModel`; ``instance`` is a canonical instance
    name of the class or ``"random"`` (then ``seed`` chooses the instance). Results of all
    plugins are merged.
    """


@hookspec
def taskgrasp_register_simulators() -> Mapping[str, Factory] | None:
    """Register robot/simulator backends: ``{name: factory}``.

    ``factory(**settings)`` returns a :class:`~taskgrasp_core.protocols.SimulatorBackend`.
    Selected by the ``sim`` config group. Results of all plugins are merged.
    """


# --- perception ----------------------------------------------------------------------------


@hookspec
def taskgrasp_register_fusion() -> Mapping[str, Factory] | None:
    """Register RGB-D fusion methods: ``{name: factory}``.

    ``factory(**settings)`` returns a :class:`~taskgrasp_core.protocols.FusionMethod` that
    turns masked views into a :class:`~taskgrasp_core.types.SurfaceCloud`. Selected by the
    ``fusion`` config group. Results of all plugins are merged.
    """


@hookspec
def taskgrasp_register_keypoint_detectors() -> Mapping[str, Factory] | None:
    """Register keypoint providers: ``{name: factory}``.

    ``factory(**settings)`` returns a :class:`~taskgrasp_core.protocols.KeypointDetector`
    (sees the views and the class's keypoint schema) or a
    :class:`~taskgrasp_core.protocols.GroundTruthKeypoints` (the oracle, which reads the
    observation's ground truth by name). Selected by the ``keypoints`` config group. Results of
    all plugins are merged.
    """


# --- task and object constraints -----------------------------------------------------------


@hookspec
def taskgrasp_register_task_models() -> Mapping[str, Factory] | None:
    """Register task model families (Section III-C): ``{name: factory}``.

    ``factory(model=..., **settings)`` returns a :class:`~taskgrasp_core.protocols.TaskModel`
    scoring every cloud point for a class and task (T_i); ``model`` is ``constraints.model``
    (None: the model of the trial's class and task). Selected by
    ``constraints.task_model.name``. The pipeline fills ``ScoringContext.point_scores`` and
    the sampler's seed weights from the one array it returns. Results of all plugins are
    merged.
    """


# --- grasp generation ----------------------------------------------------------------------


@hookspec
def taskgrasp_register_grippers() -> Mapping[str, Factory] | None:
    """Register grippers: ``{name: factory}``.

    ``factory(**settings)`` returns a :class:`~taskgrasp_core.protocols.GripperModel`.
    Selected by the ``gripper`` config group. Results of all plugins are merged.
    """


@hookspec
def taskgrasp_register_samplers() -> Mapping[str, Factory] | None:
    """Register grasp samplers: ``{name: factory}``.

    ``factory(**settings)`` returns a :class:`~taskgrasp_core.protocols.GraspSampler`.
    Selected by ``sampling.name``. Results of all plugins are merged.
    """


@hookspec
def taskgrasp_register_criteria() -> Mapping[str, Factory] | None:
    """Register grasp-quality criteria (contributors): ``{name: factory}``.

    ``factory(**settings)`` returns a callable ``(grasp, context) -> float | None`` giving a
    P_i in [0, 1] (None: not applicable, e.g. no task model). Every criterion with a weight
    in ``constraints.weights`` takes part; the core forms sum(w_i P_i) with the weights
    normalised to sum 1 (eq. 2). ``context`` is a
    :class:`~taskgrasp_core.scoring.ScoringContext`.
    """


@hookspec
def taskgrasp_register_grasp_filters() -> Mapping[str, Factory] | None:
    """Register grasp candidate filters (contributors): ``{name: factory}``.

    ``factory(**settings)`` returns a callable ``(grasp, context) -> bool``; a candidate is
    kept only if every filter in ``sampling.filters`` returns True; ``factory`` gets the
    filter's settings from ``sampling.filters.<name>``.
    """


# --- judging ---------------------------------------------------------------------------------


@hookspec
def taskgrasp_object_tasks(class_name: str) -> Sequence[str] | None:
    """The tasks this plugin can judge for objects of ``class_name``; called once the trial's
    object is built, before anything is rendered.

    Returns the task names (those :func:`taskgrasp_judge_suitability` answers for), or None
    when the plugin knows nothing of the class. The lists of all plugins are merged; a trial
    whose ``task.name`` or ``task.also_judge`` is in none of them fails with a
    :class:`~taskgrasp_core.errors.ConfigError` listing the class's tasks.
    """


@hookspec(firstresult=True)
def taskgrasp_judge_suitability(obj: ObjectModel, task: str, contacts_obj: Any) -> Any:
    """Judge whether finger contacts suit ``task``; called after execution.

    ``contacts_obj`` is a (k, 3) float64 array of finger contact points in the object frame.
    Returns an object with ``suitable: bool``, ``reason: str`` and ``contact_parts``, or None
    when the plugin cannot judge this class or task. The first non-None result is used; with
    none, result.json records ``task_suitable: null``.
    """


# --- trial outputs -------------------------------------------------------------------------


@hookspec
def taskgrasp_trial_finished(record: TrialRecord, run_dir: Path) -> None:
    """Called once at the end of every trial, after execution, with the whole record.

    Every implementation is called (observers write result.json, PLY, pictures). An observer
    that raises is reported and the others still run, so one broken writer loses no results.
    """
