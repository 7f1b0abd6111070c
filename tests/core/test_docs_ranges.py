"""docs/config.md states the valid values of every setting that declares a range, as the
code declares them (``Annotated[..., Range]`` in the signatures and dataclasses)."""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.config import SEED_HINT, WEIGHTS_HINT, ObjectChoice
from taskgrasp_core.plugins import load_registry, settings_target
from taskgrasp_core.sensor import DepthNoiseModel
from taskgrasp_core.types import ExecutionProtocol, SceneLayout
from taskgrasp_core.validation import Range, describe, hints_of

REPO = Path(__file__).resolve().parents[2]
SECTION = "## Valid values"


def _ranged(hint: Any) -> bool:
    """Whether ``hint`` declares a Range or a fixed set of choices (at any depth)."""
    if typing.get_origin(hint) is typing.Annotated:
        return any(isinstance(m, Range) for m in typing.get_args(hint)[1:])
    if typing.get_origin(hint) is typing.Literal:
        return True
    return any(_ranged(a) for a in typing.get_args(hint))


def declared() -> dict[str, str]:
    """``{config key: valid values in words}`` for every setting with a declared range."""
    out: dict[str, str] = {
        "seed": describe(SEED_HINT),
        "constraints.weights": describe(WEIGHTS_HINT),
    }
    for prefix, cls in (
        ("object", ObjectChoice),
        ("cameras", CameraRig),
        ("execution", ExecutionProtocol),
        ("layout", SceneLayout),
        ("sim.depth_noise", DepthNoiseModel),
    ):
        for name, hint in typing.get_type_hints(cls, include_extras=True).items():
            if _ranged(hint):
                out[f"{prefix}.{name}"] = describe(hint)
    registry, _ = load_registry()
    groups = {
        "fusion": ["fusion"],
        "keypoints": ["keypoints"],
        "grippers": ["gripper"],
        "samplers": ["sampling"],
        "filters": ["sampling.filters"],
        "criteria": ["constraints.criteria"],
    }
    for kind, (prefix,) in groups.items():
        for name in registry.names(kind):
            hints = hints_of(settings_target(registry.factory(kind, name, kind)))
            for param, hint in hints.items():
                if param == "return" or not _ranged(hint):
                    continue
                key = f"{prefix}.{param}"
                if kind in ("filters", "criteria"):
                    key = f"{prefix}.{name}.{param}"
                text = describe(hint)
                if key in out and out[key] != text:  # two plugins of a group differ
                    text = f"{out[key]}; {name}: {text}"
                out[key] = text
    return dict(sorted(out.items()))


def test_config_reference_states_every_declared_range():
    doc = (REPO / "docs" / "config.md").read_text()
    assert SECTION in doc
    section = doc.split(SECTION, 1)[1].split("\n## ", 1)[0]
    expected = [f"| `{k}` | {v} |" for k, v in declared().items()]
    missing = [line for line in expected if line not in section]
    assert not missing, (
        "docs/config.md, " + SECTION + ", lacks or misstates:\n" + "\n".join(missing)
    )
