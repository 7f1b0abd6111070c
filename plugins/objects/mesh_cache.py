"""On-disk cache of the slow steps of loading a mesh, and V-HACD run in a bounded subprocess.

What is cached (one ``.npz`` per entry, written atomically): the repaired mesh of a file, the
V-HACD decomposition of a collision mesh, and the per-part volume moments of a labelled
mesh. A key is the sha256 of the inputs (the file's bytes and those of the side files it
names, or the arrays) and of every parameter the result depends on, plus :data:`VERSION`, so a
changed file or parameter never reads a stale entry.

Where: the spec's ``cache_dir``, else ``$TASKGRASP_CACHE_DIR``, else
``$XDG_CACHE_HOME/taskgrasp`` (default ``~/.cache/taskgrasp``). The value ``off`` disables the
cache. An unwritable folder only costs the speed: a failed write is logged, never raised.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.validation import Range, check_fields

log = logging.getLogger(__name__)
Float = NDArray[np.float64]
VERSION = 3  # bump when a cached computation or its layout changes (3: library repair)
ENV_VAR = "TASKGRASP_CACHE_DIR"


def cache_dir(setting: str | None = None) -> Path | None:
    """The cache folder (module doc), or None when the cache is off."""
    value = setting if setting is not None else os.environ.get(ENV_VAR)
    if value is None or value == "":
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        value = os.path.join(base, "taskgrasp")
    if value.lower() == "off":
        return None
    return Path(value).expanduser() / "meshes"


def cache_key(kind: str, *parts: Any) -> str:
    """Hex key of ``kind`` and its inputs: str/bytes/arrays/JSON-able parameters."""
    h = hashlib.sha256(f"{kind}/v{VERSION}".encode())
    for p in parts:
        if isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(p, bytes):
            h.update(p)
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
        h.update(b"|")
    return f"{kind}-{h.hexdigest()[:40]}"


def cached(
    folder: Path | None, key: str, compute: Callable[[], Mapping[str, NDArray[Any]]]
) -> dict[str, NDArray[Any]]:
    """``compute()``'s arrays, read from ``folder/key.npz`` when present, else computed and
    stored there (atomically: a reader never sees half a file)."""
    if folder is not None:
        path = folder / f"{key}.npz"
        if path.is_file():
            try:
                with np.load(path, allow_pickle=False) as z:
                    return {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError) as exc:
                log.warning("mesh cache: ignoring unreadable %s (%s)", path, exc)
    out = {k: np.asarray(v) for k, v in compute().items()}
    if folder is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp.npz")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **out)
            os.replace(tmp, folder / f"{key}.npz")
        except OSError as exc:
            log.warning("mesh cache: cannot write to %s (%s); loading stays uncached", folder, exc)
    return out


# --------------------------------------------------------------------------------------------
# A subprocess that never outlives us
# --------------------------------------------------------------------------------------------

PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> Callable[[], None]:
    def preexec() -> None:
        # Linux: the kernel sends SIGKILL to the child when the parent thread exits.
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent_pid:  # the parent died before prctl took effect
            os._exit(1)

    return preexec


def run_bounded(args: Sequence[str], timeout_s: float, what: str) -> subprocess.CompletedProcess:
    """Run ``args``; kill it after ``timeout_s``, and if this process dies first.

    Raises:
        ConfigError: on timeout (``what`` says which step and setting) or a non-zero exit.
    """
    proc = subprocess.Popen(
        list(args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=_die_with_parent(os.getpid()) if sys.platform == "linux" else None,
        start_new_session=False,
    )
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise ConfigError(f"{what}: gave up after {timeout_s:g} s") from None
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    if proc.returncode != 0:
        tail = err.decode("utf-8", "replace").strip().splitlines()[-3:]
        raise ConfigError(f"{what}: failed (exit {proc.returncode}): {' | '.join(tail)}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


# --------------------------------------------------------------------------------------------
# V-HACD
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VhacdParams:
    """Settings of ``pybullet.vhacd`` (V-HACD 2) exposed as the spec's ``vhacd`` keys.

    ``resolution``: voxels in the volume; ``concavity``: allowed concavity per piece (mesh
    units); ``depth``: maximum clipping stages; ``max_vertices_per_hull``; ``min_volume_per_hull``
    (fraction of the volume); ``timeout_s``: wall-clock limit of the subprocess.
    """

    # V-HACD 2's documented ranges; the timeout keeps a stuck decomposition (a flat mesh once
    # ran for 15 minutes) from holding a trial.
    resolution: Annotated[int, Range(10000, 64000000)] = 200000
    concavity: Annotated[float, Range(0.0, 1.0)] = 0.0001
    depth: Annotated[int, Range(1, 32)] = 20
    max_vertices_per_hull: Annotated[int, Range(4, 1024)] = 32
    min_volume_per_hull: Annotated[float, Range(0.0, 0.01)] = 0.00001
    timeout_s: Annotated[float, Range(0.0, 3600.0, low_open=True)] = 120.0

    def __post_init__(self) -> None:
        check_fields(self, "vhacd")

    def key(self) -> dict[str, Any]:
        """The settings that change the result (the timeout does not)."""
        d = dict(self.__dict__)
        d.pop("timeout_s")
        return d


_VHACD_CODE = (
    "import sys, pybullet as p; a = sys.argv; "
    "p.vhacd(a[1], a[2], a[3], resolution=int(a[4]), concavity=float(a[5]), depth=int(a[6]), "
    "maxNumVerticesPerCH=int(a[7]), minVolumePerCH=float(a[8]))"
)


def vhacd_hulls(V: Float, F: NDArray[np.int64], params: VhacdParams, what: str) -> list[Float]:
    """Convex pieces of a closed mesh by V-HACD, in a bounded subprocess (:func:`run_bounded`).

    The subprocess also keeps V-HACD's console chatter out of ours; files live in a temp dir.
    """
    import trimesh

    with tempfile.TemporaryDirectory() as tmp:
        src, dst, log_path = (os.path.join(tmp, n) for n in ("in.obj", "out.obj", "log.txt"))
        with open(src, "w") as fh:
            fh.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in V)
            fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)
        p = params
        t0 = time.perf_counter()
        run_bounded(
            [sys.executable, "-c", _VHACD_CODE, src, dst, log_path, str(p.resolution),
             repr(p.concavity), str(p.depth), str(p.max_vertices_per_hull),
             repr(p.min_volume_per_hull)],
            p.timeout_s,
            f"{what}: V-HACD (vhacd.timeout_s={p.timeout_s:g}; lower vhacd.resolution or use "
            "collision: hull)",
        )  # fmt: skip
        log.info("%s: V-HACD took %.1f s", what, time.perf_counter() - t0)
        if not os.path.isfile(dst):
            raise ConfigError(f"{what}: V-HACD wrote no output")
        scene = trimesh.load(dst, file_type="obj", process=False, force="scene", split_objects=True)
        return [np.asarray(g.vertices, dtype=np.float64) for g in scene.geometry.values()]
