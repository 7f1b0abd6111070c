"""Registers the built-in object classes and the external-mesh loader with taskgrasp.

Importing this module is cheap: the generators are imported lazily, and nothing is built
until a factory is called.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from taskgrasp_core.hookspecs import Factory, hookimpl
from taskgrasp_core.types import ObjectModel


def make_screwdriver(
    *, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0
) -> ObjectModel:
    """Screwdriver (handle, shaft, tip); see :mod:`taskgrasp_plugins.objects.screwdriver`."""
    from taskgrasp_plugins.objects import screwdriver

    return screwdriver.make_screwdriver(instance=instance, seed=seed, scale=scale)


@hookimpl
def taskgrasp_register_objects() -> Mapping[str, Factory]:
    """``{class_name: factory}`` for every built-in class and ``"mesh"`` (external meshes)."""
    factories: dict[str, Any] = {"screwdriver": make_screwdriver}
    return factories
