"""Meta-test: every key of every shipped config refuses a bad value, naming the key.

Every config group option (and each experiment) is composed with Hydra's compose API, as the
console script does; then each leaf key gets bad values of its kind: the wrong type, NaN, and
numbers far out of range (+-1e12). A value is refused either by OmegaConf while the override
is applied (typed schema fields; the CLI exits 2 for it, test_cli_*), or by the checks that run
before a trial builds anything (:func:`taskgrasp_core.config.unpack`,
:func:`taskgrasp_core.pipeline.check_trial_settings` and ``check_tasks``), with a
:class:`ConfigError` whose message starts with the key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from taskgrasp_core.config import unpack
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.pipeline import check_tasks, check_trial_settings
from taskgrasp_core.plugins import load_registry
from taskgrasp_core.sensor import DepthNoiseModel

CONF = Path(str(resources.files("taskgrasp_conf")))

# Keys whose numbers have no range to probe, each with the reason. Type and NaN are still
# probed for them.
NO_RANGE: dict[str, str] = {}
# Keys that accept any value of their type, with the reason.
ANY_VALUE: dict[str, str] = {}


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def _bases() -> list[tuple[str, ...]]:
    """One override set per shipped option of every group, so every key is composed once."""
    bases: list[tuple[str, ...]] = [()]
    for group in ("fusion", "keypoints", "constraints", "sampling"):
        bases += [(f"{group}={o}",) for o in _options(group)]
    # pour is a cup's task only (the default screwdriver refuses it, test_trial_settings.py)
    bases += [(f"task={o}", "object=cup") for o in _options("task")]
    bases += [(f"+sim={o}",) for o in _options("sim")]
    bases += [(f"+gripper={o}",) for o in _options("gripper")]
    for o in _options("object"):
        bases.append(
            ("object=mesh", f"object.spec={_mug_spec()}") if o == "mesh" else (f"object={o}",)
        )
    bases += [(f"+experiment={o}",) for o in _options("experiment")]
    return bases


def _mug_spec() -> str:
    return str(resources.files("taskgrasp_plugins") / "objects" / "specs" / "pybullet_mug.yaml")


def _leaves(node: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(node, DictConfig):
        for k in node:
            key = f"{prefix}.{k}" if prefix else str(k)
            value = node._get_node(k)
            if isinstance(value, DictConfig) and len(value) > 0:
                yield from _leaves(value, key)
            else:
                yield (
                    key,
                    OmegaConf.to_container(value)
                    if OmegaConf.is_config(value)
                    else (value._value() if hasattr(value, "_value") else value),
                )


def _bad_values(key: str, value: Any) -> list[tuple[str, Any]]:
    """(what, value) pairs that must be refused for a key whose good value is ``value``."""
    ranged = not any(key.startswith(p) for p in NO_RANGE)
    if isinstance(value, bool):
        return [("wrong type", "maybe"), ("wrong type", 2.5)]
    if isinstance(value, int):
        out = [("wrong type", "abc"), ("wrong type", 1.5)]
        return out + ([("too large", 10**12), ("too small", -(10**12))] if ranged else [])
    if isinstance(value, float):
        out = [("wrong type", "abc"), ("NaN", math.nan), ("infinite", math.inf)]
        return out + ([("too large", 1e12), ("too small", -1e12)] if ranged else [])
    if isinstance(value, str | type(None)) or value == {}:
        return [("wrong type", [1, 2])]
    if isinstance(value, list):
        if value and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            out = [("wrong type", ["abc", *value[1:]]), ("NaN", [math.nan, *value[1:]])]
            if ranged:
                out += [("too large", [1e12] * len(value)), ("too small", [-1e12] * len(value))]
            return out
        if all(isinstance(v, str) for v in value):
            return [("wrong type", [[1, 2]] * max(1, len(value))), ("wrong type", "abc")]
    raise AssertionError(f"{key}: no bad value known for {value!r}; extend _bad_values")


@pytest.fixture(scope="module")
def registry_pm():
    return load_registry()


@pytest.fixture(scope="module")
def composed() -> list[tuple[tuple[str, ...], DictConfig]]:
    """Every base composed once, as the console script composes (default selection added)."""
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, with_default_selection

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        return [
            (base, compose(config_name="config", overrides=with_default_selection(list(base))))
            for base in _bases()
        ]


def _refusal(cfg: DictConfig, key: str, bad: Any, registry, pm) -> str:
    """How ``key=bad`` was refused: OmegaConf's error (naming the key) or ConfigError."""
    good = OmegaConf.select(cfg, key)
    good = OmegaConf.to_container(good) if OmegaConf.is_config(good) else good
    try:
        OmegaConf.update(cfg, key, bad, merge=False, force_add=False)
    except OmegaConfBaseException as exc:
        full_key = getattr(exc, "full_key", None)
        assert full_key is not None and str(full_key).startswith(key), (key, bad, exc)
        return "omegaconf"
    try:
        return _checked_refusal(cfg, key, bad, registry, pm)
    finally:
        OmegaConf.update(cfg, key, good, merge=False)  # the base is shared by every probe


def _checked_refusal(cfg: DictConfig, key: str, bad: Any, registry, pm) -> str:
    try:
        settings = unpack(cfg)
        check_trial_settings(settings, registry)
        if key.startswith("sim.depth_noise."):
            # The simulators build DepthNoiseModel from sim.depth_noise in their constructors.
            DepthNoiseModel(**settings.sim.settings["depth_noise"])
        if key.startswith("task."):
            cls = settings.object.name if settings.object.name != "mesh" else "cup"
            check_tasks(pm, cls, settings)
    except ConfigError as exc:
        assert str(exc).startswith(key), f"{key}={bad!r}: the error names another key: {exc}"
        return "ConfigError"
    raise AssertionError(f"{key}={bad!r} was accepted")


def _all_keys(composed) -> dict[str, tuple[DictConfig, Any]]:
    seen: dict[str, tuple[DictConfig, Any]] = {}
    for _, cfg in composed:
        for key, value in _leaves(cfg):
            seen.setdefault(key, (cfg, value))
    return seen


def test_every_shipped_config_is_valid(composed, registry_pm):
    registry, pm = registry_pm
    for _, cfg in composed:
        settings = unpack(cfg)
        check_trial_settings(settings, registry)
        if settings.object.name != "mesh":
            check_tasks(pm, settings.object.name, settings)


def test_every_key_refuses_bad_values(composed, registry_pm):
    registry, pm = registry_pm
    keys = _all_keys(composed)
    # Every group's keys took part: a key walk that found nothing would pass vacuously.
    for must in ("seed", "fusion.k_variation", "sim.timestep_s", "sim.settle_timeout_s",
                 "keypoints.min_views", "sampling.filters.table_clearance.clearance_m",
                 "constraints.criteria.contact_angle.cone_angle_deg", "execution.hold_time_s",
                 "object.spec", "sim.depth_noise.hfov_deg", "fusion.sampling_std_voxels",
                 "constraints.task_model.model_map.brush/tool_use"):  # fmt: skip
        assert must in keys, must
    failures = []
    for key, (cfg, value) in sorted(keys.items()):
        if key in ANY_VALUE:
            continue
        for what, bad in _bad_values(key, value):
            try:
                _refusal(cfg, key, bad, registry, pm)
            except AssertionError as exc:
                failures.append(f"{what}: {exc}")
    assert not failures, "\n".join(failures)
