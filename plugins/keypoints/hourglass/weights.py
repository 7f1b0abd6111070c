"""The hourglass model file: weights plus what they were trained on.

A model file is a ``torch.save`` of a plain dict (loaded with ``torch.load(weights_only=True)``,
so it cannot run code) with the keys

- ``format`` = :data:`FORMAT`, ``version`` = :data:`VERSION`,
- ``classes``: class names in channel order; ``keypoints``: class -> keypoint names (each
  class owns ``len(keypoints[class])`` consecutive heatmap channels, in that order),
- ``network``: the :class:`~.network.StackedHourglass` keyword arguments,
- ``crop``: ``{"pad_frac": ...}``, the padding the crops were trained with,
- ``training``: free-form provenance (data seed, iterations, cost, metrics),
- ``state_dict``: the network's tensors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from taskgrasp_core.errors import InputError
from taskgrasp_core.types import KeypointSchema

FORMAT = "taskgrasp-hourglass"
VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).with_name("weights") / "hourglass.pt"


@dataclass(frozen=True)
class ModelFile:
    """A loaded model file (see the module docstring for the meaning of each field)."""

    path: Path
    classes: tuple[str, ...]
    keypoints: dict[str, tuple[str, ...]]
    network: dict[str, Any]
    crop: dict[str, Any]
    training: dict[str, Any] = field(default_factory=dict)
    state_dict: dict[str, Any] = field(default_factory=dict)

    @property
    def n_channels(self) -> int:
        """Heatmap channels over all classes."""
        return sum(len(self.keypoints[c]) for c in self.classes)

    def channels(self, schema: KeypointSchema) -> slice:
        """The heatmap channels of ``schema``'s class.

        Raises :class:`InputError` naming the class (or keypoints) asked for and those the
        file was trained on when they differ.
        """
        c = schema.class_name
        if c not in self.keypoints:
            raise InputError(
                f"keypoints: model file {self.path} was trained on classes {list(self.classes)}; "
                f"asked for class {c!r}"
            )
        if tuple(schema.names) != self.keypoints[c]:
            raise InputError(
                f"keypoints: model file {self.path} has keypoints {list(self.keypoints[c])} for "
                f"class {c!r}; the schema asks for {list(schema.names)}"
            )
        start = 0
        for name in self.classes:
            if name == c:
                return slice(start, start + len(self.keypoints[c]))
            start += len(self.keypoints[name])
        raise AssertionError("unreachable: class listed in keypoints but not in classes")


def save(
    path: Path,
    *,
    state_dict: dict[str, Any],
    classes: list[str] | tuple[str, ...],
    keypoints: dict[str, list[str] | tuple[str, ...]],
    network: dict[str, Any],
    crop: dict[str, Any],
    training: dict[str, Any] | None = None,
) -> Path:
    """Write a model file (tensors moved to the CPU)."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "classes": list(classes),
        "keypoints": {c: list(v) for c, v in keypoints.items()},
        "network": dict(network),
        "crop": dict(crop),
        "training": dict(training or {}),
        "state_dict": {k: v.detach().cpu().clone() for k, v in state_dict.items()},
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load(path: Path | str | None = None) -> ModelFile:
    """Read a model file (the packaged one when ``path`` is None).

    Raises :class:`InputError` naming the file when it is missing, unreadable, not a model
    file, or of another version.
    """
    import torch

    p = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not p.is_file():
        raise InputError(f"keypoints.weights: model file {p} does not exist")
    try:
        raw = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:
        raise InputError(f"keypoints.weights: cannot read model file {p}: {err}") from err
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise InputError(f"keypoints.weights: {p} is not a {FORMAT} model file")
    if raw.get("version") != VERSION:
        raise InputError(
            f"keypoints.weights: model file {p} has version {raw.get('version')!r}; this code "
            f"reads version {VERSION}"
        )
    try:
        classes = tuple(str(c) for c in raw["classes"])
        keypoints = {str(c): tuple(str(n) for n in v) for c, v in raw["keypoints"].items()}
        missing = [c for c in classes if c not in keypoints]
        if missing:
            raise KeyError(f"keypoints of {missing}")
        return ModelFile(
            p,
            classes,
            keypoints,
            dict(raw["network"]),
            dict(raw["crop"]),
            dict(raw.get("training", {})),
            dict(raw["state_dict"]),
        )
    except (KeyError, TypeError, AttributeError) as err:
        raise InputError(f"keypoints.weights: model file {p} lacks {err}") from err
