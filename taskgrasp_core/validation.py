"""One helper that checks a setting where it enters: its type, that it is finite, its range.

A setting's range is written once, in the signature that takes it, with ``typing.Annotated``::

    def __init__(self, *, voxel_size_m: Annotated[float, Range(0.0005, 0.05)] = 0.002): ...

:func:`check_value` reads such a hint and returns the value to use, or raises
:class:`~taskgrasp_core.errors.ConfigError` naming the full config key, the value and the valid
range. The rules, the same for every key:

- an ``int`` is accepted (and converted) for a ``float``; ``bool`` and ``str`` are refused for
  numbers, a ``float`` for an ``int``;
- a ``float`` must be finite: NaN fails every bound (``not lo <= nan``), and infinity is
  refused even without one (a setting that means "no limit" is ``null``);
- a :class:`Range` applies to a number, or to every element of a sequence of numbers;
- sequences and mappings are checked element by element (``key[0]``, ``key.name``).

:func:`check_arguments` applies the hints of a whole signature, so a constructor called from
Python checks its keywords the same way the config path does (``Registry.create``).
"""

from __future__ import annotations

import functools
import inspect
import math
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from taskgrasp_core.errors import ConfigError

UINT32_MAX = 2**32 - 1  # numpy's SeedSequence takes any non-negative int; trials stay in uint32


@dataclass(frozen=True)
class Range:
    """A closed or open interval for a number (or each number of a sequence).

    ``None`` leaves a side unbounded; ``low_open``/``high_open`` exclude the end point.
    ``why`` says where a bound comes from (memory, the robot) and is added to the message.

    >>> 0.5 in Range(0, 1), 0.0 in Range(0, 1, low_open=True), float("nan") in Range()
    (True, False, False)
    >>> str(Range(0, 0.05, low_open=True)), str(Range(low=3))
    ('(0, 0.05]', '[3, inf)')
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    why: str = ""

    def __contains__(self, value: object) -> bool:
        if not isinstance(value, int | float) or isinstance(value, bool):
            return False
        v = float(value)
        if math.isnan(v):
            return False
        # Written so that NaN (already refused above) or any failed comparison means "outside".
        if self.low is not None and not (v > self.low if self.low_open else v >= self.low):
            return False
        return self.high is None or bool(v < self.high if self.high_open else v <= self.high)

    def __str__(self) -> str:
        lo = "-inf" if self.low is None else _number(self.low)
        hi = "inf" if self.high is None else _number(self.high)
        left = "(" if self.low is None or self.low_open else "["
        right = ")" if self.high is None or self.high_open else "]"
        return f"{left}{lo}, {hi}{right}"


def _number(x: float) -> str:
    """``x`` as written in a message: integers in full (a seed's 4294967295), else ``:g``."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _fail(key: str, expected: str, value: Any, range_: Range | None = None) -> ConfigError:
    why = f" ({range_.why})" if range_ is not None and range_.why else ""
    return ConfigError(f"{key}: expected {expected}{why}, got {value!r}")


def _split(hint: Any) -> tuple[Any, list[Range]]:
    """``Annotated[T, Range(...)]`` -> (T, [ranges]); any other hint -> (hint, [])."""
    if typing.get_origin(hint) is typing.Annotated:
        base, *meta = typing.get_args(hint)
        return base, [m for m in meta if isinstance(m, Range)]
    return hint, []


def describe(hint: Any) -> str:
    """A hint in words: ``a float in (0, 0.05]``, ``an integer in [3, 256]``, ``null or ...``."""
    base, ranges = _split(hint)
    where = "".join(f" in {r}" for r in ranges)
    origin = typing.get_origin(base)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(base)
        parts = ["null" if a is type(None) else describe(a) for a in args]
        return " or ".join(parts) + where
    if base is float:
        return f"a finite number{where}"
    if base is int:
        return f"an integer{where}"
    if base is bool:
        return "true or false"
    if base is str:
        return "a string"
    if origin is typing.Literal:
        return f"one of {list(typing.get_args(base))}"
    if origin in (list, tuple) or origin is Sequence or origin is typing.Sequence:
        elems = [a for a in typing.get_args(base) if a is not Ellipsis]
        inner = describe(elems[0]) if elems else "anything"
        if origin is tuple and Ellipsis not in typing.get_args(base) and elems:
            return f"a list of {len(elems)} values, each {inner}{where}"
        return f"a list, each value {inner}{where}"
    if origin is Mapping or origin is dict or base is dict or origin is typing.Mapping:
        args = typing.get_args(base)
        return f"a mapping, each value {describe(args[1])}" if len(args) == 2 else "a mapping"
    return getattr(base, "__name__", str(base))


def check_value(value: Any, hint: Any, key: str) -> Any:
    """``value`` checked against ``hint`` (module doc); the value to use.

    >>> from typing import Annotated
    >>> check_value(6, Annotated[float, Range(1, 32)], "fusion.trunc_voxel_multiplier")
    6.0
    >>> try:
    ...     check_value(float("nan"), Annotated[float, Range(0)], "execution.hold_time_s")
    ... except ConfigError as exc:
    ...     print(exc)
    execution.hold_time_s: expected a finite number in [0, inf), got nan
    """
    if hint is Any or hint is inspect.Parameter.empty:
        return value
    base, ranges = _split(hint)
    origin = typing.get_origin(base)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(base)
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        for option in options:
            try:
                return _ranged(check_value(value, option, key), ranges, key, hint)
            except ConfigError as exc:
                if len(options) == 1 and not str(exc).startswith(f"{key}: "):
                    raise  # an element's error (key[i], key.name) says more
        raise _fail(key, describe(hint), value)
    if base is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(key, describe(hint), value)
        v = float(value)
        if not math.isfinite(v):
            raise _fail(key, describe(hint), value)
        _ranged(value, ranges, key, hint)
        return v
    if base is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, describe(hint), value)
        return _ranged(int(value), ranges, key, hint)
    if base in (bool, str):
        if not isinstance(value, base):
            raise _fail(key, describe(hint), value)
        return value
    if origin is typing.Literal:
        if value not in typing.get_args(base):
            raise _fail(key, describe(hint), value)
        return value
    if origin in (list, tuple) or origin is Sequence or base in (list, tuple):
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise _fail(key, describe(hint), value)
        args = typing.get_args(base)
        fixed = origin is tuple and Ellipsis not in args and len(args) > 0
        if fixed and len(value) != len(args):
            raise _fail(key, describe(hint), value)
        items = []
        for i, v in enumerate(value):
            elem = args[i] if fixed else (args[0] if args else Any)
            if ranges:  # a range on a sequence bounds each element
                elem = typing.Annotated[(elem, *ranges)]
            items.append(check_value(v, elem, f"{key}[{i}]"))
        return tuple(items) if origin is tuple or origin is Sequence else items
    if origin is Mapping or origin is dict or base is dict or origin is typing.Mapping:
        if not isinstance(value, Mapping):
            raise _fail(key, describe(hint), value)
        args = typing.get_args(base)
        inner = args[1] if len(args) == 2 else Any
        return {k: check_value(v, inner, f"{key}.{k}") for k, v in value.items()}
    return value


def _ranged(value: Any, ranges: Sequence[Range], key: str, hint: Any) -> Any:
    for r in ranges:
        if isinstance(value, int | float) and not isinstance(value, bool) and value not in r:
            raise _fail(key, describe(hint), value, r)
    return value


def hints_of(target: Callable[..., Any] | type) -> dict[str, Any]:
    """Type hints of a function or a class's ``__init__`` (or a dataclass's fields), with
    their ``Annotated`` ranges; ``{}`` when they cannot be resolved."""
    obj: Any = target.__init__ if inspect.isclass(target) else target
    try:
        hints = typing.get_type_hints(obj, include_extras=True)
    except Exception:  # unresolvable forward references: no checks rather than a crash
        return {}
    if inspect.isclass(target) and not hints:
        try:
            hints = typing.get_type_hints(target, include_extras=True)
        except Exception:
            return {}
    return hints


def check_arguments(
    target: Callable[..., Any] | type, values: Mapping[str, Any], prefix: str
) -> dict[str, Any]:
    """Every value of ``values`` checked against the hint of the same name in ``target``'s
    signature, naming ``prefix.name``; the values to use (ints for floats converted)."""
    hints = hints_of(target)
    out = {}
    for name, value in values.items():
        key = f"{prefix}.{name}" if prefix else name
        out[name] = check_value(value, hints.get(name, Any), key)
    return out


def checked(prefix: str) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Decorate a constructor so its keywords are checked (:func:`check_arguments`) before it
    runs, naming ``prefix.name``: the same checks as the config path, for Python callers.

    The signature (and its ranges) stays visible to :func:`inspect.signature` and
    :func:`hints_of` through ``__wrapped__``.
    """

    def decorate(init: Callable[..., None]) -> Callable[..., None]:
        signature = inspect.signature(init)

        @functools.wraps(init)
        def wrapper(self: Any, *args: Any, **kwargs: Any) -> None:
            bound = signature.bind(self, *args, **kwargs)
            values = {k: v for k, v in bound.arguments.items() if k != "self"}
            init(self, **check_arguments(init, values, prefix))

        return wrapper

    return decorate


def check_fields(obj: Any, prefix: str) -> None:
    """Check a frozen dataclass's fields against their annotations in ``__post_init__``,
    replacing ints given for floats (and lists given for tuples) by the checked values."""
    hints = typing.get_type_hints(type(obj), include_extras=True)
    for name, hint in hints.items():
        if not hasattr(obj, name):
            continue
        value = getattr(obj, name)
        checked = check_value(value, hint, f"{prefix}.{name}" if prefix else name)
        if checked is not value:
            object.__setattr__(obj, name, checked)


def check_order(low_key: str, low: float, high_key: str, high: float) -> None:
    """Refuse ``low > high`` for two settings that bound each other, naming both."""
    if low > high:
        raise ConfigError(f"{low_key}: {low:g} is above {high_key} {high:g}; expected <= it")
