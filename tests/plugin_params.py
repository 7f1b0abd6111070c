"""Contract-suite parameters built from the plugin registry (STYLE.md, convention 8).

A contract suite runs against every plugin the ``taskgrasp`` entry-point group registers for
its kind, so a new backend proves itself by being registered. A registered plugin whose
module is missing or fails to import is an error of the suite (:func:`check_plugins_import`
fails), never a skip.
"""

from __future__ import annotations

from taskgrasp_core.errors import PluginError
from taskgrasp_core.plugins import Registry, build_registry, discover


def registry_and_failures() -> tuple[Registry, list[str]]:
    """The registry of every plugin that imported, and one line per plugin that did not."""
    pm, infos = discover()
    failures = [
        f"plugin {i.name!r} ({i.module}, from {i.distribution}) failed to import: {i.error}"
        for i in infos
        if i.status == "failed"
    ]
    return build_registry(pm, infos, strict=False), failures


def registered(kind: str) -> list[str]:
    """Sorted names registered for ``kind`` (e.g. ``"simulators"``, ``"fusion"``)."""
    return registry_and_failures()[0].names(kind)


def check_plugins_import() -> None:
    """Raise :class:`PluginError` naming every registered plugin whose module is missing."""
    _, failures = registry_and_failures()
    if failures:
        raise PluginError("; ".join(failures))
