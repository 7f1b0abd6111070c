"""Crash-safe files: every output is written to a temporary file and renamed over its name.

A rename within one folder is atomic on POSIX: a reader (``taskgrasp-report``, ``resume=true``)
sees the old file or the whole new one, never a file cut off by a full disk, a kill or a power
loss. :func:`strict_json` writes JSON that every parser reads (no bare ``NaN``), and says which
values it had to change.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    The temporary file is flushed and fsync'ed before the rename and removed when anything
    fails (a full disk raises ``OSError(ENOSPC)`` here, and ``path`` keeps what it had). The
    file gets the mode a plain ``open()`` would give it (or the old file's). A symlink is
    written through to its target; a path that is not a regular file (``/dev/stdout``, a pipe)
    is written in place, never replaced.
    """
    payload = data.encode("utf-8") if isinstance(data, str) else data
    path = Path(path).resolve()
    if path.exists() and not path.is_file():
        with path.open("wb") as f:
            f.write(payload)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    # mkstemp makes the file 0600; give it the mode a plain open() would (or the old file's).
    umask = os.umask(0)
    os.umask(umask)
    mode = path.stat().st_mode & 0o7777 if path.exists() else 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def clean_for_json(value: Any, where: str = "") -> tuple[Any, list[str]]:
    """``value`` with numpy scalars and arrays as plain Python, and every NaN or infinity as
    None; the second item names each replaced value (``"score.P2: nan"``).

    Mapping keys become strings; tuples become lists; anything else JSON cannot hold becomes
    its ``str``.
    """
    notes: list[str] = []

    def walk(v: Any, at: str) -> Any:
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, bool) or v is None or isinstance(v, str | int):
            return v
        if isinstance(v, float):
            if math.isfinite(v):
                return v
            notes.append(f"{at or '(root)'}: {v}")
            return None
        if isinstance(v, Mapping):
            return {str(k): walk(x, f"{at}.{k}" if at else str(k)) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [walk(x, f"{at}[{i}]") for i, x in enumerate(v)]
        return str(v)

    return walk(value, where), notes


def strict_json(value: Any) -> tuple[str, list[str]]:
    """``value`` as indented JSON that strict parsers accept (``allow_nan=False``), and the
    notes of :func:`clean_for_json` for each non-finite value written as null."""
    cleaned, notes = clean_for_json(value)
    return json.dumps(cleaned, indent=2, allow_nan=False), notes
