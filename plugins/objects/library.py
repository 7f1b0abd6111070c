"""Registers the built-in object classes and the external-mesh loader with taskgrasp.

Names: ``screwdriver``, ``cup``, ``hammer``, ``brush``, ``dustpan``, ``spoon`` (generated;
``instance`` = ``canonical_0|1|2`` or ``random`` with ``seed``) and ``mesh`` (an external mesh
from a YAML spec, setting ``spec``). The cup also accepts ``instance="pybullet_mug"``: the
shipped spec ``specs/pybullet_mug.yaml``.

Importing this module is cheap: generators are imported lazily inside the factories.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from taskgrasp_core.hookspecs import Factory, hookimpl
from taskgrasp_core.types import ObjectModel

SPEC_DIR = Path(__file__).with_name("specs")
CUP_SPEC_INSTANCES = {"pybullet_mug": SPEC_DIR / "pybullet_mug.yaml"}
CLASSES = ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")


def _module(class_name: str) -> Any:
    return importlib.import_module(f"taskgrasp_plugins.objects.{class_name}")


def canonical_instances(class_name: str) -> tuple[str, ...]:
    """Names of the canonical instances of a generated class."""
    return tuple(_module(class_name).CANONICAL)


def make_screwdriver(
    *, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0
) -> ObjectModel:
    """Screwdriver (handle, shaft, tip)."""
    return _module("screwdriver").make_screwdriver(instance=instance, seed=seed, scale=scale)


def make_cup(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """Cup (body, rim, cup_handle); ``instance="pybullet_mug"`` loads pybullet_data's mug."""
    if instance in CUP_SPEC_INSTANCES:
        from taskgrasp_plugins.objects.mesh_spec import load_mesh_object

        return load_mesh_object(spec=str(CUP_SPEC_INSTANCES[instance]), scale=scale)
    return _module("cup").make_cup(instance=instance, seed=seed, scale=scale)


def make_hammer(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """Hammer (handle, head, face, claw or peen)."""
    return _module("hammer").make_hammer(instance=instance, seed=seed, scale=scale)


def make_brush(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """Hand brush (handle, block, bristles)."""
    return _module("brush").make_brush(instance=instance, seed=seed, scale=scale)


def make_dustpan(
    *, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0
) -> ObjectModel:
    """Dustpan (handle, pan, lip)."""
    return _module("dustpan").make_dustpan(instance=instance, seed=seed, scale=scale)


def make_spoon(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """Spoon (handle, bowl)."""
    return _module("spoon").make_spoon(instance=instance, seed=seed, scale=scale)


def load_mesh_object(
    *, spec: str, scale: float = 1.0, instance: str = "", seed: int = 0
) -> ObjectModel:
    """External mesh from a YAML spec (see :mod:`taskgrasp_plugins.objects.mesh_spec`)."""
    from taskgrasp_plugins.objects import mesh_spec

    return mesh_spec.load_mesh_object(spec=spec, scale=scale, instance=instance, seed=seed)


def generated_classes() -> dict[str, Callable[..., ObjectModel]]:
    """``{class_name: factory}`` of the parametric generators."""
    return {
        "screwdriver": make_screwdriver,
        "cup": make_cup,
        "hammer": make_hammer,
        "brush": make_brush,
        "dustpan": make_dustpan,
        "spoon": make_spoon,
    }


@hookimpl
def taskgrasp_register_objects() -> Mapping[str, Factory]:
    """``{class_name: factory}`` for every built-in class and ``"mesh"`` (external meshes)."""
    return {**generated_classes(), "mesh": load_mesh_object}


@hookimpl
def taskgrasp_object_tasks(class_name: str) -> tuple[str, ...] | None:
    """The tasks of the class's suitability table; ``tool_use`` too for a class that defines
    only ``pour`` (judged as pour, as :func:`taskgrasp_judge_suitability` does)."""
    from taskgrasp_plugins.objects.suitability import valid_tasks

    tasks = valid_tasks(class_name)
    if not tasks:
        return None
    if "pour" in tasks and "tool_use" not in tasks:
        tasks = (*tasks, "tool_use")
    return tasks


@hookimpl
def taskgrasp_judge_suitability(obj: ObjectModel, task: str, contacts_obj: Any) -> Any:
    """Judge from part labels; None for a class or task without a suitability table.

    A cup's tool use is pouring (the paper's Table I puts the cup's pour model in its tool-use
    column), so ``tool_use`` is judged as ``pour`` for classes that define only ``pour``.
    """
    from taskgrasp_plugins.objects.suitability import judge_suitability, valid_tasks

    tasks = valid_tasks(obj.class_name)
    if task == "tool_use" and "tool_use" not in tasks and "pour" in tasks:
        task = "pour"
    if task not in tasks:
        return None
    return judge_suitability(obj, task, contacts_obj)
