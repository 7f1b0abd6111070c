"""Structured-config schemas, the default selection, and unpacking configs into typed settings.

The schemas of core sections are derived from the frozen dataclasses that the code uses
(:class:`~taskgrasp_core.cameras.CameraRig`, :class:`~taskgrasp_core.types.ExecutionProtocol`,
:class:`~taskgrasp_core.types.SceneLayout`), so a default lives in one place. Provider groups
(``sim``, ``gripper``, ``fusion``, ``keypoints``, ``sampling``) are open mappings whose keys
are validated against the selected plugin factory's signature when the trial is built.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Optional

from omegaconf import MISSING, DictConfig, OmegaConf

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.realism import RealismSettings
from taskgrasp_core.segmentation import SegmentationSettings
from taskgrasp_core.types import ExecutionProtocol, SceneLayout
from taskgrasp_core.validation import (
    UINT32_MAX,
    Range,
    check_fields,
    check_order,
    check_value,
)

# Provider groups the console script fills in when the user chose none (see DESIGN.md: they
# cannot be in the defaults list and still be selectable with "+group=option").
DEFAULT_SELECTION: Mapping[str, str] = {"gripper": "panda", "sim": "mujoco"}
PROVIDER_GROUPS: tuple[str, ...] = ("sim", "gripper", "fusion", "keypoints", "sampling")


def _omegaconf_type(hint: Any) -> Any:
    """Map a type hint to one OmegaConf accepts (tuples -> lists, Literal -> its base)."""
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return list[_omegaconf_type(args[0])] if args else list[Any]  # type: ignore[misc]
    if origin is typing.Literal:
        return type(typing.get_args(hint)[0])
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return Optional[_omegaconf_type(args[0])] if len(args) == 1 else Any  # noqa: UP045
    return hint


def schema_of(cls: type, name: str) -> type:
    """A mutable dataclass with the fields, types and defaults of frozen dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
            value = list(default) if isinstance(default, tuple) else default
            fld = (
                field(default_factory=lambda v=value: v)  # type: ignore[misc]
                if isinstance(value, list)
                else field(default=value)
            )
        elif f.default_factory is not dataclasses.MISSING:
            fld = field(default_factory=f.default_factory)
        else:
            fld = field(default=MISSING)
        specs.append((f.name, _omegaconf_type(hints[f.name]), fld))
    return dataclasses.make_dataclass(name, specs)


CamerasConf = schema_of(CameraRig, "CamerasConf")
ExecutionConf = schema_of(ExecutionProtocol, "ExecutionConf")
LayoutConf = schema_of(SceneLayout, "LayoutConf")
RealismConf = schema_of(RealismSettings, "RealismConf")

# Where the views come from, and who executes the grasp (docs/capture.md).
SOURCES = ("simulator", "capture")
EXECUTORS = ("simulator", "none")
MASK_MODES = ("auto", "capture", "segment", "simulator")
# The modes each source can give: a capture's own masks or segmented ones; a simulated scene's
# segmented ones (auto) or, as an ablation, the simulator's ground truth.
SOURCE_MASK_MODES = {
    "simulator": ("auto", "segment", "simulator"),
    "capture": ("auto", "capture", "segment"),
}


# Object masks for a capture without them: support-plane RANSAC plus DBSCAN clustering of
# what lies above it (taskgrasp_core.segmentation.SegmentationSettings holds the defaults).
SegmentationConf = schema_of(SegmentationSettings, "SegmentationConf")


@dataclass
class SourceConf:
    """The observation source: ``simulator`` (the ``sim`` backend renders the rig's views) or
    ``capture`` (a recorded folder at ``path``; masks from the capture or segmented)."""

    name: str = "simulator"
    path: Optional[str] = None  # noqa: UP045 - OmegaConf reads typing.Optional
    masks: str = "auto"
    segmentation: Any = field(default_factory=SegmentationConf)


@dataclass
class ExecutorConf:
    """Who executes the planned grasp: ``simulator`` (the ``sim`` backend, in the scene it
    rendered) or ``none`` (plan only: grasp.json is the output)."""

    name: str = "simulator"


@dataclass
class ObjectConf:
    """Which object, and how its pose and scale are randomised per trial.

    ``name`` is a registered object class (or ``mesh`` for an external spec); ``instance``
    and ``seed`` choose the instance; ``scale_range`` and ``yaw_range_deg`` are sampled
    uniformly with the trial seed; ``xy_jitter_m`` shifts the object on the tray.
    """

    name: str = MISSING
    instance: str = "canonical_0"
    seed: int = 0
    scale_range: list[float] = field(default_factory=lambda: [1.0, 1.0])
    yaw_range_deg: list[float] = field(default_factory=lambda: [-180.0, 180.0])
    xy_jitter_m: float = 0.03
    spec: Optional[str] = None  # noqa: UP045 - OmegaConf reads typing.Optional


@dataclass
class TaskConf:
    """The task the grasp is for (``handover``, ``tool_use`` or ``pour``), and the other tasks
    the executed grasp is judged for too (``also_judge``), so one trial fills several columns.
    """

    name: str = MISSING
    also_judge: list[str] = field(default_factory=list)


SEED_SOURCES = ("task", "uniform")
# Root-level settings' valid values (the sections' are in their dataclasses).
SEED_HINT = Annotated[int, Range(0, UINT32_MAX)]
WEIGHTS_HINT = Mapping[str, Annotated[float, Range(0.0, 1000.0)]]


@dataclass
class ConstraintsConf:
    """Criterion weights of eq. 2 (normalised to sum 1), each criterion's settings, and the
    task model.

    ``seeds`` says where the sampler's seed weights come from: ``task`` (T_i of the task
    model, the paper's method) or ``uniform`` (the baseline). ``task_model`` selects the task
    model provider (``{name: spherical_gmm, ...settings}``; null: none), and ``model`` which of
    its models scores the trial: null for the model of the trial's class and task, or a name
    such as ``screwdriver/tool_use`` (another class's model, mapped by keypoint names) or a
    model file path.
    """

    name: str = MISSING
    weights: dict[str, float] = field(default_factory=dict)
    criteria: dict[str, Any] = field(default_factory=dict)
    seeds: str = "uniform"
    model: Optional[str] = None  # noqa: UP045 - OmegaConf reads typing.Optional
    task_model: Any = None


@dataclass
class OutputConf:
    """What a trial writes besides result.json.

    ``capture`` writes the trial's views as a recorded capture (docs/capture.md) into
    ``capture/`` of the run directory; ``plan`` writes grasp.json and grasp_on_cloud.png.
    """

    cloud_ply: bool = True
    scene_png: bool = True
    candidates_png: bool = True  # the best five candidates with the hand's geometry
    views_png: bool = False
    capture: bool = False
    plan: bool = True


@dataclass
class RootConf:
    """The whole trial configuration.

    ``resume``: keep a complete, valid result.json already in the run's folder (written for
    the same config) instead of running the trial again; see docs/sweeps.md.
    """

    seed: int = 0
    resume: bool = False
    object: ObjectConf = field(default_factory=ObjectConf)
    task: TaskConf = field(default_factory=TaskConf)
    constraints: ConstraintsConf = field(default_factory=ConstraintsConf)
    cameras: Any = field(default_factory=CamerasConf)
    execution: Any = field(default_factory=ExecutionConf)
    layout: Any = field(default_factory=LayoutConf)
    output: OutputConf = field(default_factory=OutputConf)
    source: SourceConf = field(default_factory=SourceConf)
    executor: ExecutorConf = field(default_factory=ExecutorConf)
    realism: Any = field(default_factory=RealismConf)
    sim: Any = None
    gripper: Any = None
    fusion: Any = None
    keypoints: Any = None
    sampling: Any = None


def register_schemas() -> None:
    """Store the root schema in Hydra's ConfigStore (idempotent)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="taskgrasp_schema", node=RootConf)


def with_default_selection(overrides: Sequence[str]) -> list[str]:
    """Append ``+gripper=panda`` / ``+sim=mujoco`` unless the overrides select that group.

    A selection is an override whose key, without ``+``/``++``/``~``, is the group name.
    """
    out = list(overrides)
    chosen = set()
    for o in overrides:
        key = o.split("=", 1)[0].lstrip("+~")
        chosen.add(key)
    for group, option in DEFAULT_SELECTION.items():
        if group not in chosen:
            out.append(f"+{group}={option}")
    return out


# --------------------------------------------------------------------------------------------
# Unpacking at the edge
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ProviderChoice:
    """A provider group resolved to its plugin name and plain settings."""

    group: str
    name: str
    settings: Mapping[str, Any]


@dataclass(frozen=True)
class ObjectChoice:
    """The object part of the config, unpacked and checked (``object.*`` ranges)."""

    name: str
    instance: str
    seed: Annotated[int, Range(0, UINT32_MAX)]
    scale_range: Annotated[tuple[float, float], Range(0.0, 10.0, low_open=True)]
    yaw_range_deg: Annotated[tuple[float, float], Range(-360.0, 360.0)]
    # The tray's floor is 0.50 x 0.40 m: a larger shift puts the object on its wall.
    xy_jitter_m: Annotated[float, Range(0.0, 0.2)]
    spec: str | None

    def __post_init__(self) -> None:
        check_fields(self, "object")
        check_order(
            "object.scale_range[0]", self.scale_range[0], "object.scale_range[1]",
            self.scale_range[1],
        )  # fmt: skip
        check_order(
            "object.yaw_range_deg[0]", self.yaw_range_deg[0], "object.yaw_range_deg[1]",
            self.yaw_range_deg[1],
        )  # fmt: skip


@dataclass(frozen=True)
class SourceChoice:
    """The observation source, unpacked: ``name`` in :data:`SOURCES`; for a capture its
    folder, the mask mode (:data:`MASK_MODES`) and the segmentation settings."""

    name: str = "simulator"
    path: str | None = None
    masks: str = "auto"
    segmentation: Mapping[str, Any] = field(default_factory=dict)


def unpack_source(cfg: DictConfig) -> tuple[SourceChoice, str]:
    """``source`` and ``executor`` as typed values, refusing combinations that cannot run."""
    node = cfg.get("source")
    data = _plain(node, "source")
    if node is not None:
        _check_keys(node, SourceConf, "source")
    name = str(data.get("name", "simulator"))
    if name not in SOURCES:
        raise ConfigError(f"source.name: expected one of {list(SOURCES)}, got {name!r}")
    masks = str(data.get("masks", "auto"))
    if masks not in SOURCE_MASK_MODES[name]:
        raise ConfigError(
            f"source.masks: expected one of {list(SOURCE_MASK_MODES[name])} with "
            f"source={name}, got {masks!r}"
        )
    path = data.get("path")
    if name == "capture" and not path:
        raise ConfigError(
            "source.path: source=capture needs the capture folder, e.g. "
            "source.path=/data/capture_01 (docs/capture.md)"
        )
    seg = dict(data.get("segmentation") or {})
    _check_keys(OmegaConf.create(seg), SegmentationConf, "source.segmentation")
    SegmentationSettings(**seg)  # ranges checked here, before anything is built
    ex_node = cfg.get("executor")
    executor = str(_plain(ex_node, "executor").get("name", "simulator")) if ex_node else "simulator"
    if executor not in EXECUTORS:
        raise ConfigError(f"executor.name: expected one of {list(EXECUTORS)}, got {executor!r}")
    if name == "capture" and executor == "simulator":
        raise ConfigError(
            "executor.name: 'simulator' executes in the scene the simulator rendered, and "
            "source=capture has none; use executor=none (the grasp is written to grasp.json)"
        )
    return SourceChoice(name, None if path is None else str(path), masks, seg), executor


@dataclass(frozen=True)
class TrialSettings:
    """Everything a trial needs, as typed values; built from a config by :func:`unpack`."""

    seed: int
    object: ObjectChoice
    task: str
    also_judge: tuple[str, ...]
    weights: Mapping[str, float]
    criteria_settings: Mapping[str, Mapping[str, Any]]
    filters: Mapping[str, Mapping[str, Any]]
    seeds: str
    task_model: ProviderChoice | None
    task_model_name: str | None
    sim: ProviderChoice
    gripper: ProviderChoice
    fusion: ProviderChoice
    keypoints: ProviderChoice
    sampling: ProviderChoice
    rig: CameraRig
    protocol: ExecutionProtocol
    layout: SceneLayout
    output: OutputConf
    config: Mapping[str, Any]
    source: SourceChoice = field(default_factory=lambda: SourceChoice())
    executor: str = "simulator"
    realism: RealismSettings = field(default_factory=RealismSettings)


def _plain(node: Any, key: str) -> dict[str, Any]:
    """A config node as a plain dict with string keys (``{}`` for None)."""
    data = OmegaConf.to_container(node, resolve=True) if node is not None else {}
    if not isinstance(data, dict):
        raise ConfigError(f"{key}: expected a mapping, got {data!r}")
    return {str(k): v for k, v in data.items()}


def _provider(cfg: DictConfig, group: str) -> ProviderChoice:
    node = cfg.get(group)
    if node is None:
        raise ConfigError(
            f"{group}: no {group} selected; choose one with +{group}=<option> "
            f"(default {DEFAULT_SELECTION.get(group, 'none')})"
        )
    data = _plain(node, group)
    if "name" not in data:
        raise ConfigError(f"{group}: expected a mapping with a 'name' key, got {data!r}")
    name = data.pop("name")
    if group == "sampling":
        data.pop("filters", None)  # core-level: the filters every candidate must pass
    return ProviderChoice(group, str(name), data)


def _filters(node: Any) -> dict[str, dict[str, Any]]:
    """``sampling.filters`` as name -> settings: a list of names, or a mapping of name to its
    settings (``{table_clearance: {clearance_m: 0.003}}``)."""
    if node is None:
        return {}
    data = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
    if isinstance(data, list):
        return {str(name): {} for name in data}
    if isinstance(data, dict):
        out = {}
        for key, settings in data.items():
            name = str(key)
            if settings is not None and not isinstance(settings, dict):
                raise ConfigError(
                    f"sampling.filters.{name}: expected a mapping of settings or null, got "
                    f"{settings!r}"
                )
            out[name] = dict(settings or {})
        return out
    raise ConfigError(
        f"sampling.filters: expected a list of filter names or a mapping name -> settings, "
        f"got {data!r}"
    )


def _pair(value: Any, key: str) -> tuple[Any, Any]:
    """``[low, high]`` as a tuple; the numbers are checked by :class:`ObjectChoice`."""
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=True)
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ConfigError(f"{key}: expected [low, high], got {value!r}")
    return value[0], value[1]


def _build(cls: type, node: Any, key: str) -> Any:
    data = _plain(node, key)
    valid = {f.name for f in dataclasses.fields(cls)}
    for k in data:
        if k not in valid:
            raise ConfigError(f"{key}.{k}: unknown key; valid keys: {sorted(valid)}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for k, v in data.items():
        if typing.get_origin(hints[k]) is tuple and isinstance(v, list):
            v = tuple(v)
        kwargs[k] = v
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{key}: {exc}") from exc


def _check_keys(node: Any, schema: type, key: str) -> None:
    """Keys added with ``+key=...`` bypass the struct flag; reject those the schema lacks."""
    valid = {f.name for f in dataclasses.fields(schema)}
    for k in _plain(node, key or "config"):
        if k not in valid:
            where = f"{key}.{k}" if key else k
            raise ConfigError(f"{where}: unknown key; valid keys: {sorted(valid)}")


def unpack(cfg: DictConfig) -> TrialSettings:
    """Turn a composed config into :class:`TrialSettings`, naming the key of any bad value."""
    _check_keys(cfg, RootConf, "")
    for name, schema in (
        ("object", ObjectConf),
        ("task", TaskConf),
        ("constraints", ConstraintsConf),
        ("output", OutputConf),
    ):
        _check_keys(cfg[name], schema, name)
    o = cfg.object
    obj = ObjectChoice(
        name=str(o.name),
        instance=str(o.instance),
        seed=o.seed,
        scale_range=_pair(o.scale_range, "object.scale_range"),
        yaw_range_deg=_pair(o.yaw_range_deg, "object.yaw_range_deg"),
        xy_jitter_m=o.xy_jitter_m,
        spec=None if o.spec is None else str(o.spec),
    )
    sampling = cfg.get("sampling")
    filters = _filters(sampling.get("filters") if sampling is not None else None)
    criteria_settings = _plain(cfg.constraints.criteria, "constraints.criteria")
    weights = check_value(
        _plain(cfg.constraints.weights, "constraints.weights"),
        WEIGHTS_HINT,
        "constraints.weights",
    )
    seeds = str(cfg.constraints.seeds)
    if seeds not in SEED_SOURCES:
        raise ConfigError(f"constraints.seeds: expected one of {list(SEED_SOURCES)}, got {seeds!r}")
    task_model = None
    if cfg.constraints.get("task_model") is not None:
        tm = _plain(cfg.constraints.task_model, "constraints.task_model")
        if "name" not in tm:
            raise ConfigError(
                f"constraints.task_model: expected a mapping with a 'name' key, got {tm!r}"
            )
        task_model = ProviderChoice("constraints.task_model", str(tm.pop("name")), tm)
    elif seeds == "task":
        raise ConfigError(
            "constraints.seeds: 'task' draws seeds from a task model, but "
            "constraints.task_model is null; set one or use seeds=uniform"
        )
    source, executor = unpack_source(cfg)
    model = cfg.constraints.get("model")
    if model is not None and task_model is None:
        raise ConfigError(
            f"constraints.model: {model!r} names a task model, but constraints.task_model is "
            "null; set a task model provider"
        )
    return TrialSettings(
        seed=check_value(cfg.seed, SEED_HINT, "seed"),
        object=obj,
        task=check_value(cfg.task.name, str, "task.name"),
        also_judge=tuple(
            check_value(list(cfg.task.get("also_judge") or ()), list[str], "task.also_judge")
        ),
        weights=weights,
        criteria_settings={k: dict(v or {}) for k, v in criteria_settings.items()},
        filters=filters,
        seeds=seeds,
        task_model=task_model,
        task_model_name=None if model is None else str(model),
        sim=_provider(cfg, "sim"),
        gripper=_provider(cfg, "gripper"),
        fusion=_provider(cfg, "fusion"),
        keypoints=_provider(cfg, "keypoints"),
        sampling=_provider(cfg, "sampling"),
        rig=_build(CameraRig, cfg.cameras, "cameras"),
        protocol=_build(ExecutionProtocol, cfg.execution, "execution"),
        layout=_build(SceneLayout, cfg.layout, "layout"),
        output=OutputConf(**_plain(cfg.output, "output")),
        config=_plain(cfg, "config"),
        source=source,
        executor=executor,
        realism=_build(RealismSettings, cfg.get("realism"), "realism"),
    )
