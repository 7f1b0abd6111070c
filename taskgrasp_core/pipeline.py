"""One trial, stage by stage: scene, views, fusion, keypoints, grasp generation, execution.

The pipeline knows no plugin by name: every stage is a provider built from the registry with
the settings of its config group. A failure in any stage ends the trial with ``status="error"``
and the stage and reason recorded, and the observers still write what was produced.
"""

from __future__ import annotations

import logging
import math
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pluggy

from taskgrasp_core.config import TrialSettings
from taskgrasp_core.errors import ConfigError, TaskGraspError
from taskgrasp_core.geometry import invert, make_pose, rot_z, transform_points
from taskgrasp_core.plugins import Registry, factory_parameters
from taskgrasp_core.protocols import (
    FusionMethod,
    GraspSampler,
    GripperModel,
    KeypointDetector,
    SimulatorBackend,
)
from taskgrasp_core.scoring import GraspFilter, Scorer, ScoringContext, normalised_weights
from taskgrasp_core.types import (
    CameraSpec,
    ExecutionResult,
    Keypoints3D,
    ObjectModel,
    RGBDView,
    SceneSpec,
    SceneState,
    ScoredGrasp,
    SurfaceCloud,
)

log = logging.getLogger("taskgrasp")


@dataclass
class TrialRecord:
    """Everything one trial produced; observers turn it into files.

    Fields stay None when the trial ended before the stage that fills them.
    """

    settings: TrialSettings
    status: str = "running"  # "ok" | "no_grasp" | "error"
    error: str | None = None
    error_stage: str | None = None
    config_error: bool = False  # the failure was a bad config value (the user's to fix)
    object: ObjectModel | None = None
    scale: float = 1.0
    T_world_obj_initial: np.ndarray | None = None
    scene: SceneState | None = None
    views: tuple[RGBDView, ...] = ()
    cloud: SurfaceCloud | None = None
    keypoints: Keypoints3D | None = None
    keypoints_truth: Keypoints3D | None = None
    candidates: tuple[ScoredGrasp, ...] = ()
    best: ScoredGrasp | None = None
    n_seeds: int = 0
    n_closed: int = 0
    execution: ExecutionResult | None = None
    suitability: Any = None
    overview_camera: CameraSpec | None = None
    overview_before: np.ndarray | None = None
    overview_after: np.ndarray | None = None
    timings_s: dict[str, float] = field(default_factory=dict)


@contextmanager
def _stage(record: TrialRecord, name: str) -> Iterator[None]:
    t0 = time.perf_counter()
    try:
        yield
    except Exception as exc:
        record.status = "error"
        record.error_stage = name
        record.error = f"{type(exc).__name__}: {exc}"
        record.config_error = isinstance(exc, ConfigError)
        if not isinstance(exc, TaskGraspError):
            log.debug("stage %s failed:\n%s", name, traceback.format_exc())
        raise
    finally:
        # A stage entered twice (the before/after pictures) accumulates its time.
        record.timings_s[name] = record.timings_s.get(name, 0.0) + time.perf_counter() - t0


def object_kwargs(
    factory: Callable[..., Any], settings: TrialSettings, scale: float
) -> dict[str, Any]:
    """Keyword arguments for an object factory: those of instance/seed/scale/spec it takes."""
    o = settings.object
    params = factory_parameters(factory)
    candidates: dict[str, Any] = {"instance": o.instance, "seed": o.seed, "scale": scale}
    if o.spec is not None:
        candidates["spec"] = o.spec
    out = {k: v for k, v in candidates.items() if k in params}
    for name, param in params.items():
        if param.default is param.empty and name not in out:
            raise ConfigError(f"object.{name}: required for object {o.name!r}, got none")
    if o.spec is not None and "spec" not in params:
        raise ConfigError(
            f"object.spec: object {o.name!r} takes no spec file; use object=mesh for external "
            "meshes"
        )
    return out


def initial_object_pose(
    obj: ObjectModel, settings: TrialSettings, rng: np.random.Generator
) -> np.ndarray:
    """Seeded pose on the tray: random yaw and xy jitter, lowest vertex 2 mm above the floor."""
    o = settings.object
    yaw = math.radians(rng.uniform(*o.yaw_range_deg))
    R = rot_z(yaw)
    V = obj.vertices_obj @ R.T
    jitter = rng.uniform(-o.xy_jitter_m, o.xy_jitter_m, size=2)
    cx, cy = settings.layout.tray_center_xy_m
    # Centre the object's footprint, not its frame origin, on the tray.
    centre = 0.5 * (V[:, :2].min(axis=0) + V[:, :2].max(axis=0))
    t = (
        cx + jitter[0] - centre[0],
        cy + jitter[1] - centre[1],
        settings.layout.support_z_m - float(V[:, 2].min()) + 0.002,
    )
    return make_pose(R, t)


def run_trial(
    settings: TrialSettings, registry: Registry, pm: pluggy.PluginManager, run_dir: Path
) -> TrialRecord:
    """Run one trial and notify observers; never raises for a failure inside the trial."""
    record = TrialRecord(settings)
    sim: SimulatorBackend | None = None
    try:
        sim = _run_stages(record, settings, registry, pm)
    except Exception:
        if record.status != "error":  # failure outside a stage
            record.status = "error"
            record.error = traceback.format_exc(limit=3)
    finally:
        if sim is not None:
            try:
                sim.close()
            except Exception:
                log.warning("simulator close failed", exc_info=True)
    notify_observers(pm, record, run_dir)
    return record


def _run_stages(
    record: TrialRecord, settings: TrialSettings, registry: Registry, pm: pluggy.PluginManager
) -> SimulatorBackend:
    rng = np.random.default_rng(settings.seed)
    with _stage(record, "object"):
        factory = registry.factory("objects", settings.object.name, "object.name")
        record.scale = float(rng.uniform(*settings.object.scale_range))
        obj = factory(**object_kwargs(factory, settings, record.scale))
        record.object = obj
        T_init = initial_object_pose(obj, settings, rng)
        record.T_world_obj_initial = T_init
    with _stage(record, "plugins"):
        sim = registry.create("simulators", settings.sim.name, settings.sim.settings, "sim")
        fusion: FusionMethod = registry.create(
            "fusion", settings.fusion.name, settings.fusion.settings, "fusion"
        )
        detector: KeypointDetector = registry.create(
            "keypoints", settings.keypoints.name, settings.keypoints.settings, "keypoints"
        )
        gripper: GripperModel = registry.create(
            "grippers", settings.gripper.name, settings.gripper.settings, "gripper"
        )
        sampler: GraspSampler = registry.create(
            "samplers", settings.sampling.name, settings.sampling.settings, "sampling"
        )
        weights = normalised_weights(settings.weights)
        criteria = {
            name: registry.create(
                "criteria",
                name,
                settings.criteria_settings.get(name, {}),
                f"constraints.criteria.{name}",
            )
            for name in settings.weights
        }
        filters: dict[str, GraspFilter] = {
            name: registry.create("filters", name, opts, f"sampling.filters.{name}")
            for name, opts in settings.filters.items()
        }
    with _stage(record, "scene"):
        scene = SceneSpec(settings.layout, obj, T_init)
        record.scene = sim.reset(scene, settings.seed)
    with _stage(record, "render"):
        cameras = settings.rig.cameras(settings.layout)
        record.views = sim.render(cameras)
    with _stage(record, "fusion"):
        record.cloud = fusion.fuse(record.views)
    with _stage(record, "keypoints"):
        record.keypoints_truth = sim.keypoints_world()
        record.keypoints = detector.detect(record.views, obj, record.keypoints_truth)
    with _stage(record, "grasp_generation"):
        context = ScoringContext(
            cloud=record.cloud,
            gripper=gripper.spec,
            support_z_m=record.scene.support_z_m,
            task=settings.task,
            object_class=obj.class_name,
            keypoints=record.keypoints,
        )
        scorer = Scorer(criteria, weights, context)

        def accept(g: Any) -> bool:
            return all(f(g, context) for f in filters.values())

        gen = sampler.generate(
            record.cloud, gripper, record.scene.support_z_m, None, scorer, accept, rng
        )
        record.candidates = gen.candidates
        record.best = gen.best
        record.n_seeds, record.n_closed = gen.n_seeds, gen.n_closed
    if settings.output.scene_png:
        with _stage(record, "picture"):
            record.overview_camera = settings.rig.overview(settings.layout)
            record.overview_before = sim.render([record.overview_camera])[0].rgb
    if record.best is None:
        record.status = "no_grasp"
        return sim
    with _stage(record, "execution"):
        record.execution = sim.execute(record.best.grasp, gripper.spec, settings.protocol)
    with _stage(record, "suitability"):
        record.suitability = judge(pm, record)
    if settings.output.scene_png and record.overview_camera is not None:
        with _stage(record, "picture"):
            record.overview_after = sim.render([record.overview_camera])[0].rgb
    record.status = "ok"
    return sim


def judge(pm: pluggy.PluginManager, record: TrialRecord) -> Any:
    """Ask the suitability hook about the fingers' contacts (engine contacts if any, else the
    planned ones), in the object frame at its rest pose."""
    if record.object is None or record.execution is None or record.scene is None:
        return None
    contacts = record.execution.finger_contacts_obj
    if len(contacts) == 0 and record.best is not None:
        contacts = transform_points(
            invert(record.scene.T_world_obj), record.best.grasp.contacts_world
        )
    return pm.hook.taskgrasp_judge_suitability(
        obj=record.object, task=record.settings.task, contacts_obj=contacts
    )


def notify_observers(pm: pluggy.PluginManager, record: TrialRecord, run_dir: Path) -> list[str]:
    """Call every observer; one that raises is logged and the others still run.

    Returns the names of observers that failed.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    failed = []
    for impl in pm.hook.taskgrasp_trial_finished.get_hookimpls():
        try:
            impl.function(record=record, run_dir=run_dir)
        except Exception:
            failed.append(impl.plugin_name)
            log.error("observer %s failed:\n%s", impl.plugin_name, traceback.format_exc())
    return failed


def summary(record: TrialRecord) -> Mapping[str, Any]:
    """A one-line-able summary for the console."""
    ex = record.execution
    return {
        "status": record.status,
        "stable": None if ex is None else ex.stable,
        "raise_cm": None if ex is None else round(ex.final_height_m * 100, 1),
        "score": None if record.best is None else round(record.best.total, 3),
        "error": record.error,
    }
