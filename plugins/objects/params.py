"""Instance selection shared by the generators: canonical names, seeded random draws, checks.

Each generator describes its parameters as a frozen dataclass with

* ``RANGES``: ``{field: (low, high)}`` for continuous parameters (SI units, the field name
  carries the unit), drawn uniformly for random instances;
* ``CHOICES``: ``{field: (option, ...)}`` for discrete design choices, drawn uniformly;
* ``CANONICAL``: named, hand-picked instances (inside the ranges).

``instance="random"`` with ``seed=s`` draws every field from ``numpy.random.default_rng``
seeded with ``(class salt, s)``, so the same seed always gives the same instance and classes
do not share random streams. A generator may add ``feasible(params) -> bool`` for what a box
of ranges cannot say (a brush whose handle outweighs its bristle pad would tip onto its butt):
a draw it rejects is followed by the next draw of the same stream, so every seed whose first
draw is feasible keeps the instance it always had.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import numpy as np

from taskgrasp_core.errors import ConfigError

P = TypeVar("P")

MAX_DRAWS = 100
MIN_SCALE = 0.25
MAX_SCALE = 4.0


def check_scale(scale: Any, class_name: str) -> float:
    """Validate the ``scale`` setting of a factory."""
    if isinstance(scale, bool) or not isinstance(scale, int | float):
        raise ConfigError(
            f"object.scale for {class_name}: expected a number, got {type(scale).__name__}"
        )
    s = float(scale)
    if not (math.isfinite(s) and MIN_SCALE <= s <= MAX_SCALE):
        raise ConfigError(
            f"object.scale for {class_name}: expected a number in [{MIN_SCALE}, {MAX_SCALE}], "
            f"got {scale!r}"
        )
    return s


def check_params(
    params: Any,
    ranges: Mapping[str, tuple[float, float]],
    choices: Mapping[str, tuple[str, ...]],
    class_name: str,
) -> None:
    """Raise :class:`ConfigError` if a parameter lies outside its range or choices."""
    for name, (lo, hi) in ranges.items():
        v = getattr(params, name)
        if not (lo - 1e-12 <= v <= hi + 1e-12):
            raise ConfigError(
                f"{class_name} parameter {name}: expected a value in [{lo}, {hi}], got {v}"
            )
    for name, opts in choices.items():
        v = getattr(params, name)
        if v not in opts:
            raise ConfigError(f"{class_name} parameter {name}: expected one of {opts}, got {v!r}")


def sample_params(
    cls: type[P],
    ranges: Mapping[str, tuple[float, float]],
    choices: Mapping[str, tuple[str, ...]],
    class_name: str,
    seed: int,
    feasible: Callable[[P], bool] | None = None,
) -> P:
    """Draw a random parameter set, deterministic in ``(class_name, seed)``.

    With ``feasible``, draws are repeated from the same stream until one passes (at most
    ``MAX_DRAWS``; more means the ranges and the predicate disagree, a bug of the generator).
    """
    salt = zlib.crc32(class_name.encode())
    rng = np.random.default_rng([salt, int(seed)])
    for _ in range(MAX_DRAWS):
        values: dict[str, Any] = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if f.name in ranges:
                lo, hi = ranges[f.name]
                values[f.name] = float(rng.uniform(lo, hi))
            elif f.name in choices:
                opts = choices[f.name]
                values[f.name] = opts[int(rng.integers(len(opts)))]
        params = cls(**values)
        if feasible is None or feasible(params):
            return params
    raise RuntimeError(
        f"internal: {class_name} seed {seed}: no feasible parameters in {MAX_DRAWS} draws"
    )


def resolve_instance(
    cls: type[P],
    *,
    class_name: str,
    instance: Any,
    seed: Any,
    canonical: Mapping[str, P],
    ranges: Mapping[str, tuple[float, float]],
    choices: Mapping[str, tuple[str, ...]],
    feasible: Callable[[P], bool] | None = None,
) -> tuple[P, str]:
    """Parameters and instance name for ``instance`` (a canonical name or ``"random"``)."""
    valid = [*canonical, "random"]
    if not isinstance(instance, str):
        raise ConfigError(
            f"object.instance for {class_name}: expected a string, one of {valid}; got {instance!r}"
        )
    if instance == "random":
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise ConfigError(
                f"object.seed for {class_name}: expected an integer, got {type(seed).__name__}"
            )
        if seed < 0:
            raise ConfigError(f"object.seed for {class_name}: expected >= 0, got {seed}")
        params = sample_params(cls, ranges, choices, class_name, int(seed), feasible)
        name = f"random_{int(seed)}"
    elif instance in canonical:
        params = canonical[instance]
        name = instance
    else:
        raise ConfigError(
            f"object.instance for {class_name}: unknown instance {instance!r}; valid: {valid}"
        )
    check_params(params, ranges, choices, class_name)
    return params, name
