"""Plugin discovery and the registry of named providers.

Built-in plugins and third-party packages are found the same way: modules named in the
``taskgrasp`` entry-point group. ``TASKGRASP_BLOCK_PLUGINS`` (comma-separated entry-point names)
blocks plugins before they are imported, so a broken one can be switched off.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import pluggy

from taskgrasp_core import hookspecs
from taskgrasp_core.errors import ConfigError, PluginError
from taskgrasp_core.validation import check_value, hints_of

ENTRY_POINT_GROUP = "taskgrasp"
BLOCK_ENV = "TASKGRASP_BLOCK_PLUGINS"

# Provider kinds: the registration hook and the config key that selects one.
PROVIDER_HOOKS: Mapping[str, str] = {
    "objects": "taskgrasp_register_objects",
    "simulators": "taskgrasp_register_simulators",
    "fusion": "taskgrasp_register_fusion",
    "keypoints": "taskgrasp_register_keypoint_detectors",
    "grippers": "taskgrasp_register_grippers",
    "samplers": "taskgrasp_register_samplers",
    "criteria": "taskgrasp_register_criteria",
    "filters": "taskgrasp_register_grasp_filters",
    "task_models": "taskgrasp_register_task_models",
}


@dataclass(frozen=True)
class PluginInfo:
    """One discovered plugin: its entry-point name, module, distribution and fate."""

    name: str
    module: str
    distribution: str
    status: str  # "loaded" | "blocked" | "failed"
    error: str = ""


@dataclass
class Registry:
    """Named factories of every provider kind, with the plugin that registered each."""

    factories: dict[str, dict[str, Callable[..., Any]]] = field(default_factory=dict)
    owners: dict[str, dict[str, str]] = field(default_factory=dict)

    def names(self, kind: str) -> list[str]:
        """Sorted names registered for ``kind``."""
        return sorted(self.factories.get(kind, {}))

    def factory(self, kind: str, name: str, key: str) -> Callable[..., Any]:
        """The factory called ``name``; ``key`` is the config key that asked for it."""
        found = self.factories.get(kind, {})
        if name not in found:
            raise ConfigError(
                f"{key}: unknown {kind} plugin {name!r}; registered: {sorted(found) or 'none'}"
            )
        return found[name]

    def create(self, kind: str, name: str, settings: Mapping[str, Any], key: str) -> Any:
        """Build provider ``name`` of ``kind`` from plain ``settings`` checked against the
        factory's signature (unknown key or wrong type -> ConfigError naming ``key.field``)."""
        factory = self.factory(kind, name, key)
        checked = check_settings(factory, settings, key)
        return factory(**checked)


def _blocked() -> set[str]:
    return {s.strip() for s in os.environ.get(BLOCK_ENV, "").split(",") if s.strip()}


def _entry_points() -> list[metadata.EntryPoint]:
    return sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)


def discover(
    extra: Iterable[tuple[str, object]] = (),
) -> tuple[pluggy.PluginManager, list[PluginInfo]]:
    """Build a plugin manager from the entry-point group plus ``extra`` (name, module) pairs.

    Returns the manager and a report of every plugin found. Import failures are recorded, not
    raised; :func:`build_registry` raises them (by name) when a trial needs the plugins.
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    blocked = _blocked()
    infos: list[PluginInfo] = []
    seen: set[str] = set()
    for ep in _entry_points():
        if ep.name in seen:
            continue
        seen.add(ep.name)
        dist = ep.dist.name if ep.dist is not None else "?"
        if ep.name in blocked:
            infos.append(PluginInfo(ep.name, ep.value, dist, "blocked"))
            continue
        try:
            module = ep.load()
        except Exception as exc:  # a third-party import can fail in any way
            infos.append(
                PluginInfo(ep.name, ep.value, dist, "failed", f"{type(exc).__name__}: {exc}")
            )
            continue
        pm.register(module, name=ep.name)
        infos.append(PluginInfo(ep.name, ep.value, dist, "loaded"))
    for name, module in extra:
        if name in blocked:
            infos.append(PluginInfo(name, getattr(module, "__name__", "?"), "<extra>", "blocked"))
            continue
        pm.register(module, name=name)
        infos.append(PluginInfo(name, getattr(module, "__name__", "?"), "<extra>", "loaded"))
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"a plugin implements a hook that has no spec: {exc}") from exc
    return pm, infos


def build_registry(
    pm: pluggy.PluginManager, infos: Iterable[PluginInfo] = (), strict: bool = True
) -> Registry:
    """Collect every provider registration; a failed plugin raises when ``strict``."""
    if strict:
        for info in infos:
            if info.status == "failed":
                raise PluginError(
                    f"plugin {info.name!r} ({info.module}, from {info.distribution}) failed to "
                    f"import: {info.error}. Block it with {BLOCK_ENV}={info.name}"
                )
    reg = Registry()
    for kind, hook_name in PROVIDER_HOOKS.items():
        reg.factories[kind] = {}
        reg.owners[kind] = {}
        hook = getattr(pm.hook, hook_name)
        for impl in reversed(hook.get_hookimpls()):
            result = impl.function()
            if result is None:
                continue
            if not isinstance(result, Mapping):
                raise PluginError(
                    f"plugin {impl.plugin_name!r}: {hook_name} must return a mapping of name to "
                    f"factory, got {type(result).__name__}"
                )
            for name, factory in result.items():
                if name in reg.factories[kind]:
                    raise PluginError(
                        f"{kind} plugin name {name!r} registered twice: by "
                        f"{reg.owners[kind][name]!r} and {impl.plugin_name!r}"
                    )
                if not callable(factory):
                    raise PluginError(
                        f"plugin {impl.plugin_name!r}: {kind} {name!r} is not callable"
                    )
                reg.factories[kind][name] = factory
                reg.owners[kind][name] = impl.plugin_name
    return reg


def load_registry(
    extra: Iterable[tuple[str, object]] = (),
) -> tuple[Registry, pluggy.PluginManager]:
    """Discover plugins and build the registry, raising on broken plugins."""
    pm, infos = discover(extra)
    return build_registry(pm, infos, strict=True), pm


# --------------------------------------------------------------------------------------------
# Settings checked against a factory's signature
# --------------------------------------------------------------------------------------------


def factory_parameters(factory: Callable[..., Any]) -> dict[str, inspect.Parameter]:
    """Keyword parameters of a factory (a class's ``__init__`` or a function)."""
    target = factory.__init__ if inspect.isclass(factory) else factory
    params = inspect.signature(target).parameters
    return {
        n: p
        for n, p in params.items()
        if n != "self" and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    }


def settings_target(factory: Callable[..., Any]) -> Callable[..., Any]:
    """What declares a factory's settings: the factory, or for a lazy factory that takes
    ``**settings`` and names the real constructor in ``settings_of`` (a zero-argument
    callable returning it), that constructor."""
    of = getattr(factory, "settings_of", None)
    return of() if callable(of) else factory


def check_settings(
    factory: Callable[..., Any], settings: Mapping[str, Any], key: str
) -> dict[str, Any]:
    """Reject unknown keys, and values of the wrong type, not finite or out of the range the
    factory's signature declares (:mod:`taskgrasp_core.validation`), naming ``key.field``.

    Returns the settings to pass (an int given for a float converted).
    """
    target = settings_target(factory)
    params = factory_parameters(target)
    accepts_any = any(
        p.kind == p.VAR_KEYWORD for p in inspect.signature(target).parameters.values()
    )
    hints = hints_of(target)
    out: dict[str, Any] = {}
    for name, value in settings.items():
        if name not in params and not accepts_any:
            raise ConfigError(
                f"{key}.{name}: unknown setting; valid settings: {sorted(params) or 'none'}"
            )
        out[name] = check_value(value, hints.get(name, Any), f"{key}.{name}")
    return out
