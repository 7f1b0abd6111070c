"""Sweeps that keep their work: job state files, resume, failure records, progress, summary.

Every job of a multirun writes a small state file, ``<sweep dir>/.taskgrasp/jobs/<num>.json``,
when it starts and when it ends (through a temporary file and a rename, like every output).
The files are the one channel that works the same with every launcher (the local one, joblib,
Ray, submitit): the parent process reads them for the progress bar and the closing summary, and
a launcher reads them to learn which job a dead worker was running. result.json stays the
record of a trial; a state file only says where a job is.

States: ``running``, ``done`` (the trial ran and its result.json was written; its status may
still be ``error``), ``skipped`` (``resume=true`` found a complete, valid result.json for the
same config), ``failed`` (no trial result: the job's config did not compose, its result could
not be written, or its worker died). docs/sweeps.md describes the whole scheme.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from hydra.experimental.callback import Callback

from taskgrasp_core.files import clean_for_json, write_atomic

log = logging.getLogger("taskgrasp")

JOBS_DIR = Path(".taskgrasp") / "jobs"
STATES = ("running", "done", "skipped", "failed")
# Failures that say nothing about the trial itself: resume reruns a result recorded with one of
# these stages. Any other recorded error (a stage that raised) is the trial's result, repeated
# exactly by a rerun with the same seed; delete its result.json to rerun it anyway.
RERUN_STAGES = ("worker", "config", "job", "output")
# Config keys that may differ between a sweep and its resumption.
RESUME_IGNORED_KEYS = ("resume",)


# ---------------------------------------------------------------------------------------------
# Job state files
# ---------------------------------------------------------------------------------------------


def job_state_path(sweep_dir: Path, num: int) -> Path:
    """The state file of job ``num`` of the sweep in ``sweep_dir``."""
    return Path(sweep_dir) / JOBS_DIR / f"{int(num)}.json"


def write_job_state(sweep_dir: Path, num: int, state: str, **fields: Any) -> dict[str, Any]:
    """Write job ``num``'s state (one of :data:`STATES`) with ``fields``; returns what was
    written. ``fields`` usually hold ``overrides``, ``run_dir``, ``status``, ``error_stage``,
    ``error``, ``started`` and ``note``; ``pid``, ``host`` and ``updated`` are added."""
    if state not in STATES:
        raise ValueError(f"job state {state!r} is not one of {STATES}")  # an invariant
    data = {
        "num": int(num),
        "state": state,
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "updated": time.time(),
        **fields,
    }
    path = job_state_path(sweep_dir, num)
    path.parent.mkdir(parents=True, exist_ok=True)
    cleaned, _ = clean_for_json(data)
    write_atomic(path, json.dumps(cleaned, indent=1))
    return cleaned


def read_job_state(sweep_dir: Path, num: int) -> dict[str, Any] | None:
    """Job ``num``'s state, or None when it has none (or an unreadable one)."""
    try:
        data = json.loads(job_state_path(sweep_dir, num).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def read_job_states(sweep_dir: Path, since: float = 0.0) -> dict[int, dict[str, Any]]:
    """Every job's state updated at or after ``since`` (epoch seconds), by job number.

    ``since`` leaves out the states a sweep's earlier run left behind.
    """
    out: dict[int, dict[str, Any]] = {}
    folder = Path(sweep_dir) / JOBS_DIR
    if not folder.is_dir():
        return out
    for path in folder.glob("*.json"):
        try:
            data = json.loads(path.read_text())
            num = int(data["num"])
            if float(data.get("updated", 0.0)) >= since:
                out[num] = data
        except (OSError, ValueError, KeyError, TypeError):
            continue  # being replaced right now, or not ours: the next poll reads it
    return out


# ---------------------------------------------------------------------------------------------
# Resume
# ---------------------------------------------------------------------------------------------


def _comparable(config: Mapping[str, Any]) -> Any:
    cleaned, _ = clean_for_json({k: v for k, v in config.items() if k not in RESUME_IGNORED_KEYS})
    return json.loads(json.dumps(cleaned, sort_keys=True))


def resumable_result(run_dir: Path, config: Mapping[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """The result.json in ``run_dir`` when a resumed sweep may keep it, else None and why.

    Kept: a strict-JSON file of the current schema that ``taskgrasp-report`` reads without
    complaint, written for the same config (``resume`` aside), whose status is not a failure
    of the machinery around the trial (:data:`RERUN_STAGES`).
    """
    from taskgrasp_core.outputs import RESULT_SCHEMA_VERSION
    from taskgrasp_core.report import DamagedResultError, read_trial

    path = Path(run_dir) / "result.json"
    if not path.is_file():
        return None, "no result.json"
    try:
        read_trial(path)
        result = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (DamagedResultError, OSError, ValueError) as exc:
        return None, f"result.json is damaged: {exc}"
    if result.get("schema_version") != RESULT_SCHEMA_VERSION:
        return None, (
            f"result.json has schema {result.get('schema_version')!r}, this taskgrasp writes "
            f"{RESULT_SCHEMA_VERSION}"
        )
    if result.get("status") == "error" and result.get("error_stage") in RERUN_STAGES:
        return None, f"the last try failed in {result.get('error_stage')}: {result.get('error')}"
    stored = result.get("config")
    if not isinstance(stored, dict) or _comparable(stored) != _comparable(config):
        return None, "result.json was written for another config"
    return result, ""


def _no_constant(name: str) -> Any:
    raise ValueError(f"not strict JSON: bare {name}")


# ---------------------------------------------------------------------------------------------
# Failures without a trial record
# ---------------------------------------------------------------------------------------------


def record_failure(
    run_dir: Path | None, config: Mapping[str, Any] | None, stage: str, error: str
) -> None:
    """Write a result.json with ``status: error``, ``stage`` and ``error`` into ``run_dir``
    for a job that has no trial record (its worker died, its config did not build). Names come
    from ``config`` where it has them. Never raises: the state file still says what happened."""
    if run_dir is None:
        return
    from taskgrasp_core.outputs import failure_result

    try:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        data, _ = clean_for_json(failure_result(config or {}, stage, error))
        write_atomic(Path(run_dir) / "result.json", json.dumps(data, indent=2, allow_nan=False))
    except Exception:
        log.error("could not record the failure of %s (%s: %s)", run_dir, stage, error)


def job_config(run_dir: Path) -> dict[str, Any] | None:
    """The config Hydra saved for the job in ``run_dir`` (``.hydra/config.yaml``), or None."""
    import yaml

    try:
        data = yaml.safe_load((Path(run_dir) / ".hydra" / "config.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    return data if isinstance(data, dict) else None


def record_dead_worker(
    sweep_dir: Path, num: int, overrides: Sequence[str], error: str
) -> dict[str, Any]:
    """Record job ``num`` as failed in stage ``worker``: its state file and, where the job had
    got as far as its folder, a result.json. Returns the new state."""
    old = read_job_state(sweep_dir, num) or {}
    run_dir = old.get("run_dir")
    if run_dir:
        record_failure(Path(run_dir), job_config(Path(run_dir)), "worker", error)
    return write_job_state(
        sweep_dir,
        num,
        "failed",
        overrides=list(overrides),
        run_dir=run_dir,
        status="error",
        error_stage="worker",
        error=error,
        started=old.get("started"),
    )


# ---------------------------------------------------------------------------------------------
# Counting, the progress bar and the summary
# ---------------------------------------------------------------------------------------------


@dataclass
class Counts:
    """What the jobs of a sweep have come to so far."""

    total: int | None
    running: int = 0
    done: int = 0  # a trial ran to its result (any status)
    failed: int = 0  # ``failed`` states and trials whose status is error
    skipped: int = 0  # resume kept the result
    statuses: dict[str, int] = field(default_factory=dict)
    failures: list[dict[str, Any]] = field(default_factory=list)

    @property
    def finished(self) -> int:
        """Jobs that will not change any more in this run (done, failed or skipped)."""
        return self.done + self.skipped + sum(1 for f in self.failures if f["state"] == "failed")

    @property
    def missing(self) -> int:
        """Jobs due that have no final state (unknown when the total is)."""
        return 0 if self.total is None else max(0, self.total - self.finished)


def count(states: Mapping[int, Mapping[str, Any]], total: int | None) -> Counts:
    """Tally job states: a ``done`` or ``skipped`` job whose trial ended in error counts as
    failed too, so the exit code and the summary say whether any job failed."""
    c = Counts(total=total)
    for num in sorted(states):
        s = states[num]
        state = s.get("state")
        status = s.get("status")
        if state == "running":
            c.running += 1
            continue
        if state == "done":
            c.done += 1
        elif state == "skipped":
            c.skipped += 1
        if state in ("done", "skipped") and status:
            c.statuses[str(status)] = c.statuses.get(str(status), 0) + 1
        if state == "failed" or status == "error":
            c.failed += 1
            c.failures.append(dict(s))
    return c


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def rate_and_eta(c: Counts, elapsed_s: float) -> tuple[float | None, float | None]:
    """Trials per minute of the trials run in this session (skipped ones cost nothing and are
    left out), and the seconds left at that rate (None while unknown)."""
    ran = c.done + sum(1 for f in c.failures if f["state"] == "failed")
    if ran == 0 or elapsed_s <= 0:
        return None, None
    rate = ran / elapsed_s * 60.0
    left = None if c.total is None else max(0, c.total - c.finished) / rate * 60.0
    return rate, left


def summary_line(c: Counts, elapsed_s: float, sweep_dir: Path) -> str:
    """The one closing line of a sweep."""
    rate, _ = rate_and_eta(c, elapsed_s)
    total = "?" if c.total is None else str(c.total)
    statuses = ", ".join(f"{v} {k}" for k, v in sorted(c.statuses.items()))
    parts = [
        f"{c.done} done" + (f" ({statuses})" if statuses else ""),
        f"{c.failed} failed",
        f"{c.skipped} skipped (resume)",
    ]
    if c.total is not None:
        parts.append(f"{c.missing} missing")
    speed = "" if rate is None else f", {rate:.1f} trials/min"
    return (
        f"taskgrasp sweep: {total} jobs: {', '.join(parts)} in {_duration(elapsed_s)}{speed}; "
        f"{sweep_dir}"
    )


def failure_lines(c: Counts, limit: int = 20) -> list[str]:
    """One line per failed job: its number, overrides, stage and error."""
    out = []
    for f in c.failures[:limit]:
        overrides = " ".join(f.get("overrides") or [])
        error = str(f.get("error") or "").splitlines()
        out.append(
            f"  job {f.get('num')} ({overrides}): {f.get('error_stage')}: "
            f"{error[0] if error else ''}"
        )
    if len(c.failures) > limit:
        out.append(f"  ... and {len(c.failures) - limit} more (taskgrasp-report lists them all)")
    return out


def expand_jobs(hydra: Mapping[str, Any]) -> list[tuple[str, ...]] | None:
    """The override lists of every job of a basic-sweeper multirun, from its ``hydra`` node.

    Hydra's basic sweeper expands ``hydra.sweeper.params`` and then the command line's task
    overrides into their cartesian product; this calls the same expansion. None when the sweep
    uses another sweeper or the expansion fails (a glob sweep, a Hydra without the function).
    """
    try:
        sweeper = hydra.get("sweeper") or {}
        if not str(sweeper.get("_target_", "")).endswith("BasicSweeper"):
            return None
        params = sweeper.get("params") or {}
        args = [f"{k}={v}" for k, v in params.items()] + list(hydra["overrides"]["task"])
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        from hydra.core.override_parser.overrides_parser import OverridesParser

        overrides = OverridesParser.create().parse_overrides(args)
        batches = BasicSweeper.split_arguments(overrides, None)
        return [tuple(job) for batch in batches for job in batch]
    except Exception:  # any failure here costs only the total of the progress bar
        return None


class SweepProgress:
    """A progress bar (tqdm, on stderr) fed by the job state files, and the closing summary.

    ``poll_s`` is how often the state files are read. The bar is drawn only when ``stream``
    is a terminal or ``force`` is set; the summary is always printed.
    """

    def __init__(
        self,
        sweep_dir: Path,
        total: int | None,
        stream: TextIO | None = None,
        poll_s: float = 1.0,
        force: bool = False,
    ) -> None:
        self.sweep_dir = Path(sweep_dir)
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.poll_s = poll_s
        self.started = time.time()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        is_tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.draw = force or is_tty
        self._bar: Any = None

    def counts(self) -> Counts:
        """The counts of this run's job states."""
        return count(read_job_states(self.sweep_dir, since=self.started - 1.0), self.total)

    def postfix(self, c: Counts) -> str:
        """``done 3, failed 1, skipped 2, running 2, 4.0 trials/min, 1m30s left``."""
        rate, left = rate_and_eta(c, time.time() - self.started)
        parts = [
            f"done {c.done}",
            f"failed {c.failed}",
            f"skipped {c.skipped}",
            f"running {c.running}",
            "-- trials/min" if rate is None else f"{rate:.1f} trials/min",
            "-- left" if left is None else f"{_duration(left)} left",
        ]
        return ", ".join(parts)

    def update(self) -> Counts:
        """Read the state files and redraw the bar."""
        c = self.counts()
        if self._bar is not None:
            self._bar.n = c.finished
            self._bar.set_postfix_str(self.postfix(c), refresh=False)
            self._bar.refresh()
        return c

    def start(self) -> SweepProgress:
        """Start polling in a daemon thread (it never keeps the process alive)."""
        if self.draw:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                file=self.stream,
                unit="trial",
                dynamic_ncols=True,
                bar_format="{desc}{percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}]"
                "{postfix}",
                desc="sweep ",
            )
        self._thread = threading.Thread(target=self._run, name="taskgrasp-progress", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.poll_s):
            try:
                self.update()
            except Exception:  # a progress bar must never end a sweep
                log.debug("progress update failed", exc_info=True)

    def stop(self) -> Counts:
        """Stop polling, close the bar, print the summary (and the failures); the counts."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        c = self.update()
        if self._bar is not None:
            self._bar.close()
        elapsed = time.time() - self.started
        lines = [summary_line(c, elapsed, self.sweep_dir), *failure_lines(c)]
        print("\n".join(lines), file=self.stream, flush=True)
        return c


# The sweep of this process, started by SweepCallback.on_multirun_start (one at a time).
_ACTIVE: SweepProgress | None = None
LAST: Counts | None = None  # the counts of the last sweep this process ran


def start_sweep(sweep_dir: Path, total: int | None) -> SweepProgress:
    """Start the progress bar of a sweep (stopping one still running)."""
    global _ACTIVE
    if _ACTIVE is not None:
        _ACTIVE.stop()
    _ACTIVE = SweepProgress(sweep_dir, total).start()
    return _ACTIVE


def finish_sweep() -> Counts | None:
    """Stop the running sweep's bar and print its summary; None when none runs."""
    global _ACTIVE, LAST
    if _ACTIVE is None:
        return None
    LAST = _ACTIVE.stop()
    _ACTIVE = None
    return LAST


def sweep_exit_code(c: Counts) -> int:
    """0 when every job due ran or was kept without a failure; 1 otherwise."""
    return 1 if c.failed or c.missing else 0


class SweepCallback(Callback):
    """Hydra callback (``hydra.callbacks.taskgrasp_sweep``): the progress bar and the summary
    of every multirun, in the process that launches the jobs."""

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        """Count the jobs and start the bar."""
        from omegaconf import OmegaConf

        hydra = OmegaConf.to_container(config.hydra, resolve=False)
        jobs = (
            expand_jobs({str(k): v for k, v in hydra.items()}) if isinstance(hydra, dict) else None
        )
        start_sweep(Path(str(config.hydra.sweep.dir)), None if jobs is None else len(jobs))

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        """Stop the bar and print the summary."""
        finish_sweep()
