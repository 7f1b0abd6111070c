"""One trial, stage by stage: observation, fusion, keypoints, grasp generation, execution.

Where the views come from (``source``: the simulator renders them, or a recorded capture is
loaded) and who executes the grasp (``executor``: the simulator, or none) are separate
choices; planning reads only the :class:`~taskgrasp_core.types.Observation`.

The pipeline knows no plugin by name: every stage is a provider built from the registry with
the settings of its config group. A failure in any stage ends the trial with ``status="error"``
and the stage and reason recorded, and the observers still write what was produced.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pluggy

from taskgrasp_core.config import SourceChoice, TrialSettings
from taskgrasp_core.errors import CaptureError, ConfigError, InputError, TaskGraspError
from taskgrasp_core.geometry import make_pose, rot_z
from taskgrasp_core.plugins import Registry, check_settings, factory_parameters
from taskgrasp_core.protocols import (
    FusionMethod,
    GraspSampler,
    GripperModel,
    GroundTruthKeypoints,
    KeypointDetector,
    SimulatorBackend,
    TaskModel,
)
from taskgrasp_core.realism import apply_realism, realism_rng
from taskgrasp_core.records import KEYPOINTS_FROM_DETECTOR, KEYPOINTS_FROM_TRUTH, TrialRecord
from taskgrasp_core.scoring import (
    Criterion,
    GraspFilter,
    Scorer,
    ScoringContext,
    normalised_weights,
)
from taskgrasp_core.types import (
    NO_CONTACT_AT_THE_END,
    GripperSpec,
    Keypoints3D,
    ObjectModel,
    Observation,
    RGBDView,
    SceneLayout,
    SceneSpec,
    Suitability,
    SurfaceCloud,
    TaskScores,
)

log = logging.getLogger("taskgrasp")


@contextmanager
def _stage(record: TrialRecord, name: str) -> Iterator[None]:
    t0 = time.perf_counter()
    try:
        yield
    except Exception as exc:
        record.status = "error"
        record.error_stage = name
        record.error = f"{type(exc).__name__}: {exc}"
        # A bad config value or capture folder is the user's to fix (exit code 2).
        record.config_error = isinstance(exc, ConfigError | CaptureError)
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


def class_tasks(pm: pluggy.PluginManager, class_name: str) -> tuple[str, ...]:
    """Every task some plugin judges for ``class_name`` (hook ``taskgrasp_object_tasks``)."""
    found: dict[str, None] = {}
    for tasks in pm.hook.taskgrasp_object_tasks(class_name=class_name):
        found.update(dict.fromkeys(str(t) for t in tasks or ()))
    return tuple(found)


def check_tasks(pm: pluggy.PluginManager, class_name: str, settings: TrialSettings) -> None:
    """Refuse a ``task.name`` or ``task.also_judge`` entry that no plugin judges for the class.

    Without this a screwdriver asked to ``pour`` ran and recorded ``task_suitable: null``.
    """
    known = class_tasks(pm, class_name)
    asked = [("task.name", settings.task)]
    asked += [(f"task.also_judge[{i}]", t) for i, t in enumerate(settings.also_judge)]
    for key, task in asked:
        if task not in known:
            raise ConfigError(
                f"{key}: {task!r} is not a task of class {class_name!r}; its tasks: "
                f"{list(known) or 'none (no plugin judges this class)'}"
            )


# A draw whose footprint would lie on the tray's wall is drawn again (initial_object_pose).
TRAY_WALL_CLEARANCE_M = 0.005
MAX_PLACEMENT_DRAWS = 200


def initial_object_pose(
    obj: ObjectModel, settings: TrialSettings, rng: np.random.Generator
) -> np.ndarray:
    """Seeded pose in the tray: random yaw and xy jitter, lowest vertex 2 mm above the floor,
    the footprint inside the tray's walls.

    A person sets an object down inside the tray, not across its rim: a yaw and jitter whose
    footprint comes within :data:`TRAY_WALL_CLEARANCE_M` of a wall's inner face are drawn
    again (the first draw that fits is kept, so an object that fits at once gets the pose it
    always got). Before this check a 290 x 340 mm dustpan turned near 45 degrees rested
    propped on a wall and jammed between two of them, held there by 20-30 N of wall contact
    when the hand lifted it (docs/objects.md, "Hard shapes").

    Raises:
        ConfigError: no draw fits (the object is too large for ``layout.tray_size_m``).
    """
    o, layout = settings.object, settings.layout
    cx, cy = layout.tray_center_xy_m
    inner = np.asarray(layout.tray_size_m) - 2.0 * layout.tray_wall_thickness_m
    room = 0.5 * inner - TRAY_WALL_CLEARANCE_M  # half the floor the footprint may cover
    for _ in range(MAX_PLACEMENT_DRAWS):
        R = rot_z(math.radians(rng.uniform(*o.yaw_range_deg)))
        V = obj.vertices_obj @ R.T
        jitter = rng.uniform(-o.xy_jitter_m, o.xy_jitter_m, size=2)
        lo, hi = V[:, :2].min(axis=0), V[:, :2].max(axis=0)
        if np.all(0.5 * (hi - lo) + np.abs(jitter) <= room):
            break
    else:
        size = (obj.vertices_obj.max(axis=0) - obj.vertices_obj.min(axis=0))[:2]
        raise ConfigError(
            f"object {obj.class_name!r} ({obj.instance}, {size[0]:.3f} x {size[1]:.3f} m) does "
            f"not fit inside the tray (layout.tray_size_m {tuple(layout.tray_size_m)} less "
            f"{layout.tray_wall_thickness_m} m walls and {TRAY_WALL_CLEARANCE_M} m clearance) "
            f"in {MAX_PLACEMENT_DRAWS} draws of object.yaw_range_deg and object.xy_jitter_m: "
            "expected a larger layout.tray_size_m, a smaller object.scale_range or a narrower "
            "object.yaw_range_deg"
        )
    # Centre the object's footprint, not its frame origin, on the tray.
    centre = 0.5 * (lo + hi)
    t = (
        cx + jitter[0] - centre[0],
        cy + jitter[1] - centre[1],
        layout.support_z_m - float(V[:, 2].min()) + 0.002,
    )
    return make_pose(R, t)


def run_trial(
    settings: TrialSettings, registry: Registry, pm: pluggy.PluginManager, run_dir: Path
) -> TrialRecord:
    """Run one trial and notify observers; never raises for a failure inside the trial."""
    record = TrialRecord(settings)
    opened: list[SimulatorBackend] = []
    try:
        _run_stages(record, settings, registry, pm, opened)
    except Exception:
        if record.status != "error":  # failure outside a stage
            record.status = "error"
            record.error = traceback.format_exc(limit=3)
    finally:
        for sim in opened:  # closed whatever stage failed
            try:
                sim.close()
            except Exception:
                log.warning("simulator close failed", exc_info=True)
    record.observer_failures = notify_observers(pm, record, run_dir)
    return record


@dataclass(frozen=True)
class Planner:
    """The providers that turn an observation into a grasp, built once per trial.

    Planning needs no simulator: it reads only the :class:`Observation` (views, class,
    support plane; ground truth only through a :class:`GroundTruthKeypoints` provider).
    """

    fusion: FusionMethod
    keypoints: KeypointDetector | GroundTruthKeypoints
    task_model: TaskModel | None
    task_model_required: bool
    gripper: GripperModel
    sampler: GraspSampler
    criteria: Mapping[str, Criterion]
    weights: Mapping[str, float]
    filters: Mapping[str, GraspFilter]
    seeds_from_task: bool


def check_trial_settings(settings: TrialSettings, registry: Registry) -> None:
    """Check every provider's settings against its factory's signature (names, types,
    ranges; :func:`~taskgrasp_core.plugins.check_settings`) without building anything, so a
    bad value fails before a simulator opens. Raises ConfigError naming the full key."""
    providers = [
        ("simulators", settings.sim, "sim"),
        ("fusion", settings.fusion, "fusion"),
        ("keypoints", settings.keypoints, "keypoints"),
        ("grippers", settings.gripper, "gripper"),
        ("samplers", settings.sampling, "sampling"),
    ]
    for kind, choice, key in providers:
        check_settings(registry.factory(kind, choice.name, f"{key}.name"), choice.settings, key)
    if settings.task_model is not None:
        tm = settings.task_model
        factory = registry.factory("task_models", tm.name, f"{tm.group}.name")
        check_settings(factory, {**tm.settings, "model": settings.task_model_name}, tm.group)
    normalised_weights(settings.weights)
    for name in settings.weights:
        key = f"constraints.criteria.{name}"
        factory = registry.factory("criteria", name, f"constraints.weights.{name}")
        check_settings(factory, settings.criteria_settings.get(name, {}), key)
    for name in settings.criteria_settings:
        if name not in settings.weights:
            raise ConfigError(
                f"constraints.criteria.{name}: settings for a criterion with no weight; "
                f"weighted criteria: {sorted(settings.weights)}"
            )
    for name, opts in settings.filters.items():
        factory = registry.factory("filters", name, f"sampling.filters.{name}")
        check_settings(factory, opts, f"sampling.filters.{name}")
    registry.factory("objects", settings.object.name, "object.name")


def build_planner(settings: TrialSettings, registry: Registry) -> Planner:
    """Create every planning provider from the registry with its config group's settings."""
    fusion: FusionMethod = registry.create(
        "fusion", settings.fusion.name, settings.fusion.settings, "fusion"
    )
    keypoints = registry.create(
        "keypoints", settings.keypoints.name, settings.keypoints.settings, "keypoints"
    )
    if not isinstance(keypoints, KeypointDetector | GroundTruthKeypoints):
        raise ConfigError(
            f"keypoints.name: {settings.keypoints.name!r} built a {type(keypoints).__name__}, "
            "which has neither detect(views, schema) nor from_truth(truth, schema)"
        )
    task_model: TaskModel | None = None
    if settings.task_model is not None:
        tm = settings.task_model
        task_model = registry.create(
            "task_models", tm.name, {**tm.settings, "model": settings.task_model_name}, tm.group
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
    seeds_from_task = settings.seeds == "task"
    # A criterion that reads the task scores with a positive weight needs them.
    reads_scores = any(getattr(criteria[n], "needs_point_scores", False) for n in weights)
    return Planner(
        fusion=fusion,
        keypoints=keypoints,
        task_model=task_model,
        task_model_required=seeds_from_task or reads_scores,
        gripper=gripper,
        sampler=sampler,
        criteria=criteria,
        weights=weights,
        filters=filters,
        seeds_from_task=seeds_from_task,
    )


def locate_keypoints(
    provider: KeypointDetector | GroundTruthKeypoints, observation: Observation
) -> tuple[Keypoints3D, str]:
    """The skeleton to plan with and where it came from.

    A detector sees the views and the schema only; the ground truth goes to a
    :class:`GroundTruthKeypoints` provider alone, and only when the source has one.
    """
    if isinstance(provider, GroundTruthKeypoints):
        if observation.keypoints_truth is None:
            raise InputError(
                f"keypoints: the {type(provider).__name__} reads ground truth, which the "
                f"observation source {observation.source or '(unnamed)'!r} does not have; "
                "choose a detector (e.g. keypoints=hourglass) for recorded data"
            )
        return provider.from_truth(observation.keypoints_truth, observation.schema), (
            KEYPOINTS_FROM_TRUTH
        )
    return provider.detect(observation.views, observation.schema), KEYPOINTS_FROM_DETECTOR


def score_points(
    planner: Planner, cloud: SurfaceCloud, keypoints: Keypoints3D, schema_class: str, task: str
) -> tuple[TaskScores | None, str | None]:
    """T_i of the task model, or (None, why) when there is none and none is required."""
    if planner.task_model is None:
        return None, "no task model configured (constraints.task_model: null)"
    try:
        return planner.task_model.point_scores(cloud, keypoints, schema_class, task), None
    except TaskGraspError as exc:
        if planner.task_model_required:
            raise
        return None, str(exc)


def plan(
    record: TrialRecord,
    planner: Planner,
    observation: Observation,
    task: str,
    rng: np.random.Generator,
) -> None:
    """Fuse, find the skeleton, score the points for the task, generate and refine grasps.

    Fills the record's cloud, keypoints, task scores and candidates stage by stage.
    """
    with _stage(record, "fusion"):
        record.cloud = planner.fusion.fuse(observation.views)
    with _stage(record, "keypoints"):
        record.keypoints, record.keypoints_source = locate_keypoints(planner.keypoints, observation)
    with _stage(record, "task_model"):
        record.task_scores, record.task_scores_note = score_points(
            planner, record.cloud, record.keypoints, observation.schema.class_name, task
        )
    with _stage(record, "grasp_generation"):
        scores = None if record.task_scores is None else record.task_scores.values
        context = ScoringContext(
            cloud=record.cloud,
            gripper=planner.gripper.spec,
            support_z_m=observation.support_z_m,
            task=task,
            object_class=observation.schema.class_name,
            keypoints=record.keypoints,
            point_scores=scores,
        )
        scorer = Scorer(planner.criteria, planner.weights, context)
        filters = planner.filters

        record.gripper = planner.gripper.spec
        filtered: dict[str, int] = {}

        def accept(g: Any) -> bool:
            for name, f in filters.items():
                if not f(g, context):
                    filtered[f"filter {name}"] = filtered.get(f"filter {name}", 0) + 1
                    return False
            return True

        # The seed weights and P3 read one and the same array (Section III-D).
        seed_weights = scores if planner.seeds_from_task else None
        gen = planner.sampler.generate(
            record.cloud,
            planner.gripper,
            observation.support_z_m,
            seed_weights,
            scorer,
            accept,
            rng,
        )
        record.candidates = gen.candidates
        record.best = gen.best
        record.n_seeds, record.n_closed = gen.n_seeds, gen.n_closed
        record.rejected = {**dict(gen.rejected), **filtered}
        record.n_refined = gen.n_refined


def observe_in_simulation(
    record: TrialRecord,
    settings: TrialSettings,
    registry: Registry,
    sim: SimulatorBackend,
    rng: np.random.Generator,
    pm: pluggy.PluginManager | None = None,
    hand: GripperSpec | None = None,
) -> Observation:
    """Make the trial's object, settle it in ``sim`` (with ``hand`` on the arm) and render the
    views.

    With ``pm``, the trial's tasks are checked against the object's class
    (:func:`check_tasks`) before the scene is built.

    The simulator is the observation source: its ground truth is set aside in the observation
    for the oracle and for result.json, never handed to a detector.
    """
    with _stage(record, "object"):
        factory = registry.factory("objects", settings.object.name, "object.name")
        record.scale = float(rng.uniform(*settings.object.scale_range))
        obj = factory(**object_kwargs(factory, settings, record.scale))
        record.object = obj
        if pm is not None:
            check_tasks(pm, obj.class_name, settings)
        T_init = initial_object_pose(obj, settings, rng)
        record.T_world_obj_initial = T_init
    with _stage(record, "scene"):
        record.scene = sim.reset(SceneSpec(settings.layout, obj, T_init, hand), settings.seed)
    with _stage(record, "render"):
        views = sim.render(settings.rig.cameras(settings.layout))
    segment = settings.source.masks != "simulator"
    iou: dict[str, float] = {}
    if segment:
        # The simulator's masks are ground truth no robot has: segment the views as a
        # capture's are, and keep only the agreement with the truth (for result.json).
        with _stage(record, "segmentation"):
            views, iou = segmented_views(
                views, record.scene.support_z_m, settings.source, tray_floor_xy(settings.layout)
            )
    record.observation = Observation(
        views=views,
        schema=obj.keypoint_schema,
        support_z_m=record.scene.support_z_m,
        keypoints_truth=sim.keypoints_world(),
        source=f"sim:{settings.sim.name}",
        masks_from="segmentation" if segment else "simulator",
        T_world_base=np.eye(4),  # the arm's base (panda_link0) is the world origin
        mask_iou=iou,
    )
    return record.observation


# The tray floor a segmentation clusters on stops this far short of the walls' inner faces:
# the walls' own points (noisy by a few mm) stay out; objects keep TRAY_WALL_CLEARANCE_M.
TRAY_WALL_MARGIN_M = 0.004


def tray_floor_xy(layout: SceneLayout) -> tuple[float, float, float, float]:
    """``(x_min, x_max, y_min, y_max)`` of the tray floor inside its walls, less
    :data:`TRAY_WALL_MARGIN_M`: the workspace a robot cell knows its bin by."""
    cx, cy = layout.tray_center_xy_m
    half = 0.5 * np.asarray(layout.tray_size_m) - layout.tray_wall_thickness_m - TRAY_WALL_MARGIN_M
    return (cx - half[0], cx + half[0], cy - half[1], cy + half[1])


def segmented_views(
    views: tuple[RGBDView, ...],
    support_z_m: float,
    source: SourceChoice,
    workspace_xy_m: tuple[float, float, float, float] | None = None,
) -> tuple[tuple[RGBDView, ...], dict[str, float]]:
    """``views`` with masks from :func:`taskgrasp_core.segmentation.segment_views` (objects
    within ``workspace_xy_m``, when given), and each view's IoU of the new mask against the
    mask it had (1.0 where both are empty)."""
    from taskgrasp_core.segmentation import SegmentationSettings, segment_views

    seg = segment_views(
        views, support_z_m, SegmentationSettings(**dict(source.segmentation)), workspace_xy_m
    )
    iou: dict[str, float] = {}
    for v, m in zip(views, seg.masks, strict=True):
        union = int(np.count_nonzero(v.mask | m))
        inter = int(np.count_nonzero(v.mask & m))
        iou[v.camera.name] = round(inter / union, 4) if union else 1.0
    out = tuple(
        RGBDView(v.camera, v.rgb, v.depth_m, m, v.depth_var_m2)
        for v, m in zip(views, seg.masks, strict=True)
    )
    return out, iou


def observe_capture(
    record: TrialRecord,
    settings: TrialSettings,
    registry: Registry,
    pm: pluggy.PluginManager | None = None,
) -> Observation:
    """Load the recorded capture at ``source.path`` and make its masks (docs/capture.md).

    The capture is the observation source: it has no simulator, no mesh and (unless a
    simulated trial wrote it) no ground truth. Masks come from the capture when every frame has
    one (``source.masks: auto``), or from :func:`taskgrasp_core.segmentation.segment_views`.
    """
    from taskgrasp_core.capture import load_capture

    src = settings.source
    assert src.path is not None  # unpack_source refuses a capture without a path
    with _stage(record, "capture"):
        cap = load_capture(src.path)
        factory = registry.factory("objects", cap.object_class, "object_class")
        if pm is not None:  # the task must be one of the capture's class
            check_tasks(pm, cap.object_class, settings)
        schema = factory().keypoint_schema
        names = [v.camera.name for v in cap.views]
        given = [n for n, m in zip(names, cap.has_masks, strict=True) if m]
        missing = [n for n, m in zip(names, cap.has_masks, strict=True) if not m]
        segment = src.masks == "segment" or (src.masks == "auto" and not given)
        if not segment and missing:
            raise CaptureError(
                f"{cap.path / 'capture.json'}: frames {missing} have no mask (field mask) while "
                f"frames {given} have one; give every frame a mask, or set source.masks=segment"
            )
        if not segment:
            empty = [v.camera.name for v in cap.views if not v.mask.any()]
            if empty:
                raise CaptureError(
                    f"{cap.path}: the masks of frames {empty} are empty (no object pixel); fix "
                    "those mask PNGs, drop the frames, or set source.masks=segment"
                )
    views = cap.views
    if segment:
        with _stage(record, "segmentation"):
            views, _ = segmented_views(views, cap.support_z_m, src)
    record.observation = Observation(
        views=views,
        schema=schema,
        support_z_m=cap.support_z_m,
        keypoints_truth=cap.keypoints_truth,
        T_world_base=cap.T_world_base,
        source=f"capture:{cap.path}",
        masks_from="segmentation" if segment else "capture",
        depth_faults={k: f.as_dict() for k, f in cap.depth_faults.items()},
    )
    return record.observation


def check_object_pixels(observation: Observation) -> None:
    """Fail, naming the frames, when no view has an object pixel with depth."""
    counts = {
        v.camera.name: int(np.count_nonzero(v.mask & (v.depth_m > 0))) for v in observation.views
    }
    if not counts or not any(counts.values()):
        raise InputError(
            f"observation: the object is outside every view: frames {sorted(counts)} have no "
            "masked pixel with depth (empty masks, or the object is not in the cameras' view)"
        )


def with_realism(
    record: TrialRecord, settings: TrialSettings, observation: Observation
) -> Observation:
    """The observation with the realism knobs applied to its views (no-op when all are off)."""
    r = settings.realism
    if not r.active:
        return observation
    with _stage(record, "realism"):
        views = apply_realism(observation.views, r, realism_rng(settings.seed))
        record.realism = {k: v for k, v in dataclasses.asdict(r).items() if v}
        record.observation = dataclasses.replace(observation, views=views)
    return record.observation


def _run_stages(
    record: TrialRecord,
    settings: TrialSettings,
    registry: Registry,
    pm: pluggy.PluginManager,
    opened: list[SimulatorBackend],
) -> None:
    rng = np.random.default_rng(settings.seed)
    from_sim = settings.source.name == "simulator"
    sim: SimulatorBackend | None = None
    with _stage(record, "plugins"):
        check_trial_settings(settings, registry)
        if from_sim or settings.executor == "simulator":
            sim = registry.create("simulators", settings.sim.name, settings.sim.settings, "sim")
            opened.append(sim)
        planner = build_planner(settings, registry)
        record.gripper_spec = planner.gripper.spec
        record.criterion_symbols = {
            name: str(getattr(crit, "paper_symbol", name))
            for name, crit in planner.criteria.items()
        }
    if from_sim:
        assert sim is not None
        observation = observe_in_simulation(
            record, settings, registry, sim, rng, pm, hand=planner.gripper.spec
        )
    else:
        observation = observe_capture(record, settings, registry, pm)
    observation = with_realism(record, settings, observation)
    with _stage(record, "fusion"):
        check_object_pixels(observation)
    plan(record, planner, observation, settings.task, rng)
    if settings.output.scene_png and sim is not None:
        with _stage(record, "picture"):
            record.overview_camera = settings.rig.overview(settings.layout)
            record.overview_before = sim.render([record.overview_camera])[0].rgb
    if record.best is None:
        record.status = "no_grasp"
        return
    if settings.executor == "none" or sim is None:
        record.status = "planned"  # grasp.json holds what a robot program needs
        return
    with _stage(record, "execution"):
        record.execution = sim.execute(record.best.grasp, planner.gripper.spec, settings.protocol)
    with _stage(record, "suitability"):
        record.judgements = judge_tasks(pm, record, (settings.task, *settings.also_judge))
        record.suitability = record.judgements.get(settings.task)
    if settings.output.scene_png and record.overview_camera is not None:
        with _stage(record, "picture"):
            record.overview_after = sim.render([record.overview_camera])[0].rgb
    record.status = "ok"


def judge_tasks(
    pm: pluggy.PluginManager, record: TrialRecord, tasks: tuple[str, ...]
) -> dict[str, Any]:
    """Ask the suitability hook about the fingers' contacts for each of ``tasks``: the contacts
    the engine reported at the end, in the object frame at its rest pose.

    The plan's own contacts are never judged (the plan that chose a grasp cannot vouch for
    it): with no engine contact, a task some judge knows gets the verdict "no contact at the
    end" (not suitable), and ``record.contacts_from`` says ``"none"``. One executed grasp
    answers for every task; a task no judge knows maps to None.
    """
    if record.object is None or record.execution is None or record.scene is None:
        return {}
    contacts = record.execution.finger_contacts_obj
    record.contacts_from = "engine" if len(contacts) else "none"
    out: dict[str, Any] = {}
    for task in dict.fromkeys(tasks):
        verdict = pm.hook.taskgrasp_judge_suitability(
            obj=record.object, task=task, contacts_obj=contacts
        )
        if verdict is not None and not len(contacts):
            verdict = Suitability(False, NO_CONTACT_AT_THE_END, ())
        out[task] = verdict
    return out


def notify_observers(
    pm: pluggy.PluginManager, record: TrialRecord, run_dir: Path
) -> dict[str, str]:
    """Call every observer; one that raises is logged and the others still run.

    Returns each failed observer's plugin name with its error (``"OSError: [Errno 28] No
    space left on device"``); empty when every observer wrote its files.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    failed: dict[str, str] = {}
    for impl in pm.hook.taskgrasp_trial_finished.get_hookimpls():
        try:
            impl.function(record=record, run_dir=run_dir)
        except Exception as exc:
            failed[impl.plugin_name] = f"{type(exc).__name__}: {exc}"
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
        "P3": None if record.best is None else _symbol_term(record, "P3"),
        "task_suitable": None if record.suitability is None else bool(record.suitability.suitable),
        "error": record.error,
    }


def _symbol_term(record: TrialRecord, symbol: str) -> float | None:
    """The best grasp's value of the criterion that declares ``symbol`` (None if none)."""
    assert record.best is not None
    for name, sym in record.criterion_symbols.items():
        if sym == symbol:
            value = record.best.terms.get(name)
            return None if value is None else round(value, 3)
    return None
