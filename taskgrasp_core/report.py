"""``taskgrasp-report``: the paper's Table I, with 95 % intervals, from runs and sweeps.

Reads every result.json under the given files and folders and writes the layout of Table I of
the paper: one row per object class, three column groups (the baseline, the handover model, the
tool-use model), each with the share of trials whose grasp was stable and the shares of stable
grasps that suit handover and tool use. Per-instance tables follow. Every percentage carries its
Wilson 95 % score interval and its counts; the paper's values stand beside ours when the trials
follow the paper's protocol. Output: Markdown (stdout or ``--md``), CSV (``--csv``), JSON
(``--json``), a bar chart PNG (``--chart``). ``--by`` keeps the older grouped table.

One bad file never stops the report: an unreadable, truncated or malformed result.json is listed
as damaged with the reason, and a sweep's job folder without a result.json (a crashed or killed
trial) is listed as missing; the rest is counted. docs/report.md documents every option, the
interval, the column mapping and the exit codes.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from taskgrasp_core.errors import InputError
from taskgrasp_core.files import write_atomic

# Exit codes (docs/report.md).
# 0: every result found was read, and no job of a sweep lacks its result.
# 1: some result.json is damaged or missing (or none was found); the rest is reported.
# 2: bad arguments: an unknown --by key, a path that does not exist, an unwritable output.
EXIT_OK = 0
EXIT_INCOMPLETE = 1
EXIT_USAGE = 2

STDERR_PROBLEMS = 20  # problems listed on stderr; the Markdown and --json list all
Z_95 = 1.959963984540054  # standard normal quantile for a two-sided 95 % interval

# Table I column groups, in the paper's order, and the measures of each group.
MODELS = ("baseline", "handover", "tool_use")
MODEL_TITLES = {"baseline": "baseline", "handover": "handover model", "tool_use": "tool-use model"}
MEASURES = ("stable", "handover_ok", "tool_use_ok")
MEASURE_TITLES = {
    "stable": "stable %",
    "handover_ok": "handover-ok % of stable",
    "tool_use_ok": "tool-use-ok % of stable",
}
# The task a model was built for -> its column group. A cup's pour is the paper's tool use.
MODEL_TASK_COLUMN = {"handover": "handover", "tool_use": "tool_use", "pour": "tool_use"}
# Judged tasks read by each suitability measure, first found wins: a cup is judged for pour.
MEASURE_TASKS = {"handover_ok": ("handover",), "tool_use_ok": ("pour", "tool_use")}

# The paper's Table I (real robot, 30 trials per cell), percentages: stable, handover-ok,
# tool-use-ok, for each column group.
PAPER_TABLE_I: dict[str, dict[str, tuple[float, float, float]]] = {
    "brush": {"baseline": (56.7, 52.9, 35.3), "handover": (83.3, 100.0, 0.0),
              "tool_use": (90.0, 0.0, 100.0)},
    "cup": {"baseline": (80.0, 83.3, 12.5), "handover": (80.0, 95.8, 4.2),
            "tool_use": (76.7, 0.0, 82.6)},
    "dustpan": {"baseline": (86.7, 100.0, 0.0), "handover": (96.7, 100.0, 0.0),
                "tool_use": (96.7, 0.0, 100.0)},
    "screwdriver": {"baseline": (83.3, 12.0, 72.0), "handover": (80.0, 91.7, 0.0),
                    "tool_use": (83.3, 0.0, 96.0)},
    "spoon": {"baseline": (70.0, 52.4, 47.6), "handover": (90.0, 88.9, 11.1),
              "tool_use": (90.0, 0.0, 100.0)},
}  # fmt: skip
# The paper's protocol (Section IV-A): lift 10 cm, hold 10 s, a parallel-jaw gripper, three
# example objects per class. The object library's instances (canonical_N, random_N) stand in
# for the paper's real objects; a user's mesh does not.
PAPER_LIFT_HEIGHT_M = 0.1
PAPER_HOLD_TIME_S = 10.0
PAPER_GRIPPER = "panda"
PAPER_INSTANCES = re.compile(r"(canonical|random)_\d+")

STATUSES = ("ok", "no_grasp", "error", "planned")
# Config keys that do not change the grasp a trial executes (what it writes, whether it resumed).
_NOT_GRASP_KEYS = ("output", "resume")


class DamagedResultError(InputError):
    """A result.json could not be read, or lacks a key (or a type) the report needs."""


# ---------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``, as fractions in [0, 1].

    ``centre = (k + z²/2) / (n + z²)``, ``half = z / (n + z²) · sqrt(k (n - k) / n + z²/4)``;
    the interval is ``centre ± half``. Unlike the normal approximation it stays inside [0, 1]
    and is not empty at 0/n or n/n, which Table I's cells often are.

    >>> [round(x, 3) for x in wilson_interval(8, 10)]
    [0.49, 0.943]
    """
    if n <= 0 or not 0 <= k <= n:
        raise InputError(f"wilson_interval: need 0 <= k <= n and n > 0; got k={k}, n={n}")
    z2 = z * z
    centre = (k + z2 / 2.0) / (n + z2)
    half = z / (n + z2) * math.sqrt(k * (n - k) / n + z2 / 4.0)
    # At 0/n and n/n the bound is exact; rounding would leave it a hair inside (or outside).
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True)
class Proportion:
    """``k`` of ``n`` trials; percentage and Wilson 95 % interval are None when ``n == 0``."""

    k: int
    n: int

    @property
    def percent(self) -> float | None:
        """100 k / n."""
        return None if self.n == 0 else 100.0 * self.k / self.n

    @property
    def interval_percent(self) -> tuple[float, float] | None:
        """The Wilson 95 % interval in percent."""
        if self.n == 0:
            return None
        lo, hi = wilson_interval(self.k, self.n)
        return 100.0 * lo, 100.0 * hi

    def cell(self) -> str:
        """``50.0 [9.5, 90.5] 1/2``, or ``-`` without trials."""
        if self.n == 0:
            return "-"
        lo, hi = self.interval_percent or (0.0, 0.0)
        return f"{self.percent:.1f} [{lo:.1f}, {hi:.1f}] {self.k}/{self.n}"


# ---------------------------------------------------------------------------------------------
# Reading one result.json
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Trial:
    """What the report needs from one readable result.json.

    ``judgements`` maps each task judged to its definite verdict (tasks judged ``null`` are
    left out). ``column`` is the Table I column group, or None with the reason in
    ``column_note``. ``executed`` is False for a trial that only planned (``executor: none``,
    a capture; status ``planned``, or ``no_grasp`` when it found none): such a trial is
    neither stable nor failed and is counted apart (:attr:`planned_only`). Trials with the
    same ``grasp_key`` executed the same grasp (the baseline run once per task), so Table I
    counts them once. ``off_protocol`` lists how the trial
    departs from the paper's protocol; empty when it follows it.
    """

    path: Path
    status: str
    object_class: str
    instance: str
    task: str
    sim: str
    fusion: str
    gripper: str
    keypoints: str
    stable: bool
    failed: bool
    judgements: Mapping[str, bool]
    column: str | None
    column_note: str
    grasp_key: str
    wall_s: float
    off_protocol: tuple[str, ...]
    error: str = ""  # '<stage>: <message>' of a trial with status error
    executed: bool = True
    # What the verdicts read: "engine" (its finger contacts at the end), "none" (it reported
    # none: "no contact at the end", never suitable), "" (a result from before schema 5).
    contacts_from: str = ""
    # The task model's exemplar object, (class, instance), when the trial scored with one.
    exemplar: tuple[str, str] | None = None
    # On an object some task model of the scan was fitted on (mark_exemplar_objects); None
    # until marked.
    on_exemplar_object: bool | None = None

    @property
    def no_contact(self) -> bool:
        """Executed and held, but the engine reported no finger contact at the end."""
        return self.status == "ok" and self.contacts_from == "none"

    @property
    def planned_only(self) -> bool:
        """A trial that planned (or found no grasp) and was never meant to execute."""
        return not self.executed and self.status in ("planned", "no_grasp")


def _type_name(value: object) -> str:
    return "null" if value is None else type(value).__name__


def _field(node: Mapping[str, Any], key: str, kinds: tuple[type, ...], where: str) -> Any:
    """``node[key]`` when it has one of ``kinds`` (a bool is not a number), else the reason."""
    if key not in node:
        raise DamagedResultError(f"missing key {where}{key}")
    value = node[key]
    is_bool = isinstance(value, bool)
    if not isinstance(value, kinds) or (is_bool and bool not in kinds):
        want = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        shown = "" if value is None else " " + json.dumps(value)[:60]
        raise DamagedResultError(f"{where}{key}: expected {want}, got {_type_name(value)}{shown}")
    return value


def _judgements(result: Mapping[str, Any], task: str) -> dict[str, bool]:
    """Verdicts per task: ``judgements`` when present, else the trial's own task."""
    raw = result.get("judgements")
    if raw is None:
        suitable = _field(result, "task_suitable", (bool, type(None)), "")
        return {} if suitable is None else {task: suitable}
    if not isinstance(raw, dict):
        raise DamagedResultError(f"judgements: expected an object, got {_type_name(raw)}")
    out: dict[str, bool] = {}
    for name, verdict in raw.items():
        if not isinstance(verdict, dict):
            raise DamagedResultError(
                f"judgements.{name}: expected an object, got {_type_name(verdict)}"
            )
        suitable = _field(verdict, "suitable", (bool, type(None)), f"judgements.{name}.")
        if suitable is not None:
            out[str(name)] = suitable
    return out


def table_column(
    constraints: Mapping[str, Any], object_class: str, task: str
) -> tuple[str | None, str]:
    """The Table I column group of a trial, or None and why it has none.

    ``baseline`` when ``constraints.name`` is ``baseline``; otherwise the task of the model
    the trial planned with: ``constraints.model`` (``"<class>/<task>"``; null or absent means
    the trial's own class and task): handover -> ``handover``, tool_use or pour -> ``tool_use``.
    """
    name = _field(constraints, "name", (str,), "config.constraints.")
    if name == "baseline":
        return "baseline", ""
    model = None
    if "model" in constraints:
        model = _field(constraints, "model", (str, type(None)), "config.constraints.")
    model = model or f"{object_class}/{task}"
    model_task = model.rpartition("/")[2]
    column = MODEL_TASK_COLUMN.get(model_task)
    if column is None:
        return None, f"model {model!r} is for task {model_task!r}, which has no Table I column"
    return column, ""


def _grasp_key(config: Mapping[str, Any], task_free: bool) -> str:
    """Identity of the executed grasp: the config, less what does not change it."""
    drop = set(_NOT_GRASP_KEYS) | ({"task"} if task_free else set())
    return json.dumps({k: v for k, v in config.items() if k not in drop}, sort_keys=True)


def _off_protocol(
    config: Mapping[str, Any], object_class: str, instance: str, gripper: str
) -> tuple[str, ...]:
    """How a trial departs from the paper's protocol (empty when it follows it)."""
    out = []
    if object_class not in PAPER_TABLE_I:
        out.append(f"class {object_class} is not in Table I")
    if not PAPER_INSTANCES.fullmatch(instance):
        out.append(
            f"instance {instance} is not an object of the library (canonical_N or random_N), "
            "which stands in for the paper's objects"
        )
    if gripper != PAPER_GRIPPER:
        out.append(f"gripper {gripper} (the paper: {PAPER_GRIPPER})")
    ex = config.get("execution")
    ex = ex if isinstance(ex, dict) else {}
    for key, paper in (("lift_height_m", PAPER_LIFT_HEIGHT_M), ("hold_time_s", PAPER_HOLD_TIME_S)):
        value = ex.get(key)
        ok = isinstance(value, int | float) and math.isclose(float(value), paper, rel_tol=1e-9)
        if not ok:
            out.append(f"execution.{key}={value} (the paper: {paper})")
    return tuple(out)


def read_trial(path: Path) -> Trial:
    """One result.json as a :class:`Trial`; :class:`DamagedResultError` says what is wrong."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DamagedResultError(f"cannot read: {exc}") from exc
    try:
        result = json.loads(text)
    except json.JSONDecodeError as exc:
        # An unterminated string or a stop at the very end: the writer was cut off.
        cut = "Unterminated" in exc.msg or exc.pos >= len(text.rstrip())
        raise DamagedResultError(
            f"not valid JSON{' (truncated?)' if cut else ''}: {exc.msg} "
            f"(line {exc.lineno}, column {exc.colno})"
        ) from exc
    if not isinstance(result, dict):
        raise DamagedResultError(f"expected a JSON object, got {_type_name(result)}")
    status = _field(result, "status", (str,), "")
    if status not in STATUSES:
        raise DamagedResultError(f"status: expected one of {list(STATUSES)}, got {status!r}")
    obj = _field(result, "object", (dict,), "")
    object_class = _field(obj, "class", (str,), "object.")
    instance = _field(obj, "instance", (str,), "object.")
    task = _field(result, "task", (str,), "")
    names = {
        k: _field(result, k, (str,), "") for k in ("sim", "fusion", "gripper", "keypoints_detector")
    }
    execution = _field(result, "execution", (dict, type(None)), "")
    if execution is None and status == "ok":
        raise DamagedResultError("execution: null in a trial with status ok")
    # Written since the source/executor split; older results were all executed in a simulator.
    executor = _field(result, "executor", (str,), "") if "executor" in result else "simulator"
    if status == "planned" and execution is not None:
        raise DamagedResultError("execution: expected null in a trial with status planned")
    stable = failed = False
    if execution is not None:
        stable = _field(execution, "stable", (bool,), "execution.")
        if "failed" in execution:
            failed = _field(execution, "failed", (bool,), "execution.")
    timings = _field(result, "timings_s", (dict,), "")
    wall_s = 0.0
    for stage, seconds in timings.items():
        seconds = _field(timings, stage, (int, float), "timings_s.")
        if not math.isfinite(seconds):
            raise DamagedResultError(f"timings_s.{stage}: not a finite number: {seconds}")
        wall_s += float(seconds)
    judgements = _judgements(result, task)
    contacts_from = result.get("contacts_from") or ""
    if contacts_from not in ("", "engine", "none"):
        raise DamagedResultError(
            f"contacts_from: expected 'engine', 'none' or null, got {contacts_from!r}"
        )
    config = _field(result, "config", (dict,), "")
    constraints = _field(config, "constraints", (dict,), "config.")
    column, note = table_column(constraints, object_class, task)
    task_free = column == "baseline" or bool(constraints.get("model"))
    return Trial(
        path=path,
        status=status,
        object_class=object_class,
        instance=instance,
        task=task,
        sim=names["sim"],
        fusion=names["fusion"],
        gripper=names["gripper"],
        keypoints=names["keypoints_detector"],
        stable=stable and status == "ok",
        failed=failed,
        judgements=judgements,
        column=column,
        column_note=note,
        grasp_key=_grasp_key(config, task_free),
        wall_s=wall_s,
        off_protocol=_off_protocol(config, object_class, instance, names["gripper"]),
        error=f"{result.get('error_stage')}: {result.get('error')}" if status == "error" else "",
        executed=executor != "none" and status != "planned",
        contacts_from=str(contacts_from),
        exemplar=_exemplar_object(result),
    )


def _exemplar_object(result: Mapping[str, Any]) -> tuple[str, str] | None:
    """(class, instance) of the exemplar of the task model that scored, when recorded."""
    tm = result.get("task_model")
    src = tm.get("exemplar") if isinstance(tm, Mapping) else None
    if isinstance(src, Mapping) and isinstance(src.get("object"), str):
        return (str(src["object"]), str(src.get("instance", "")))
    return None


def mark_exemplar_objects(trials: Sequence[Trial]) -> list[Trial]:
    """The trials with :attr:`Trial.on_exemplar_object` set: True for a trial on an object
    (class and instance) that a task model of these trials was fitted on, baseline trials
    included, so a sweep that mixes them shows the exemplars' own objects apart."""
    objects = {t.exemplar for t in trials if t.exemplar is not None}
    return [
        dataclasses.replace(t, on_exemplar_object=(t.object_class, t.instance) in objects)
        for t in trials
    ]


def mixes_exemplar_objects(trials: Sequence[Trial]) -> bool:
    """Whether some of ``trials`` are on an exemplar's object and some are not."""
    marks = {t.on_exemplar_object for t in trials if t.on_exemplar_object is not None}
    return marks == {True, False}


OBJECT_KINDS = {True: "exemplar's object", False: "unseen", None: "-"}


# ---------------------------------------------------------------------------------------------
# Finding results, and the jobs of a sweep that have none
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """A trial the report could not count: ``damaged`` (a bad result.json) or ``missing``."""

    kind: str
    path: Path
    reason: str


@dataclass
class Scan:
    """The trials read and the problems met under the given paths."""

    trials: list[Trial] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

    @property
    def damaged(self) -> list[Problem]:
        """Result files that exist but could not be used."""
        return [p for p in self.problems if p.kind == "damaged"]

    @property
    def missing(self) -> list[Problem]:
        """Jobs of a sweep (or runs) without a result.json."""
        return [p for p in self.problems if p.kind == "missing"]

    @property
    def expected(self) -> int:
        """Every trial found or known to be due: read, damaged or missing."""
        return len(self.trials) + len(self.problems)

    def summary(self) -> str:
        """``N of M trials have results (...)``."""
        parts = [f"{len(self.damaged)} damaged", f"{len(self.missing)} missing"]
        return f"{len(self.trials)} of {self.expected} trials have results ({', '.join(parts)})"


def _read_overrides(job_dir: Path) -> tuple[str, ...] | None:
    """A Hydra job's overrides (``.hydra/overrides.yaml``), or None when unreadable."""
    import yaml

    try:
        data = yaml.safe_load((job_dir / ".hydra" / "overrides.yaml").read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    return tuple(str(x) for x in data) if isinstance(data, list) else None


def expected_jobs(multirun_yaml: Path) -> list[tuple[str, ...]] | None:
    """The override lists of every job of a basic-sweeper multirun, from its multirun.yaml
    (:func:`taskgrasp_core.sweep.expand_jobs`). None when the file cannot be read or the
    expansion fails: the report then counts job folders only."""
    import yaml

    from taskgrasp_core.sweep import expand_jobs

    try:
        hydra = yaml.safe_load(multirun_yaml.read_text())["hydra"]
    except Exception:  # any failure here only costs the never-started check
        return None
    return expand_jobs(hydra) if isinstance(hydra, dict) else None


def _shared(jobs: Iterable[tuple[str, ...] | None]) -> set[str]:
    """Overrides every one of several jobs has (a sweep's fixed settings); empty for one job."""
    lists = [set(j) for j in jobs if j is not None]
    return set.intersection(*lists) if len(lists) > 1 else set()


def _said(overrides: tuple[str, ...] | None, shared: set[str]) -> str:
    if overrides is None:
        return "overrides unreadable"
    return "overrides: " + (" ".join(o for o in overrides if o not in shared) or "(none)")


def _missing_jobs(roots: Iterable[Path], results: set[Path]) -> list[Problem]:
    """Job folders (those with ``.hydra/overrides.yaml``) without a result.json, and jobs that
    a sweep's multirun.yaml expects but that have no folder. Each is named by the overrides
    that set it apart from the other jobs."""
    problems: list[Problem] = []
    job_dirs: dict[Path, tuple[str, ...] | None] = {}
    sweeps: set[Path] = set()
    for root in roots:
        for marker in root.rglob("overrides.yaml"):
            if marker.parent.name == ".hydra":
                job = marker.parent.parent.resolve()
                job_dirs[job] = _read_overrides(job)
        sweeps.update(p.resolve() for p in root.rglob("multirun.yaml"))
    shared = _shared(job_dirs.values())
    for job in sorted(job_dirs):
        if job / "result.json" not in results:
            reason = "job folder has no result.json (crashed, killed or still running)"
            problems.append(Problem("missing", job, f"{reason}; {_said(job_dirs[job], shared)}"))
    for sweep in sorted(sweeps):
        jobs = expected_jobs(sweep)
        if jobs is None:
            continue
        have = {o for d, o in job_dirs.items() if d.is_relative_to(sweep.parent) and o}
        if have and not have & set(jobs):
            continue  # the folders name their jobs differently: trust the folders only
        sweep_shared = _shared(jobs)
        for i, overrides in enumerate(jobs):
            if overrides not in have:
                reason = f"job {i} of the sweep has no folder (never started)"
                said = _said(overrides, sweep_shared)
                problems.append(Problem("missing", sweep.parent, f"{reason}; {said}"))
    return problems


def scan(paths: Iterable[Path]) -> Scan:
    """Read every result.json under ``paths`` (files or folders) and find the missing ones.

    Raises FileNotFoundError for a path that does not exist.
    """
    files: list[Path] = []
    roots: list[Path] = []
    for p in paths:
        if p.is_file():
            files.append(p)
        elif p.is_dir():
            files.extend(sorted(p.rglob("result.json")))
            roots.append(p)
        else:
            raise FileNotFoundError(f"taskgrasp-report: no such file or folder: {p}")
    out = Scan()
    seen: set[Path] = set()
    for f in files:
        if f.resolve() in seen:
            continue
        seen.add(f.resolve())
        try:
            out.trials.append(read_trial(f))
        except DamagedResultError as exc:
            out.problems.append(Problem("damaged", f, str(exc)))
    out.problems.extend(_missing_jobs(roots, {f.parent / "result.json" for f in seen}))
    out.trials = mark_exemplar_objects(out.trials)
    return out


# ---------------------------------------------------------------------------------------------
# Table I
# ---------------------------------------------------------------------------------------------


@dataclass
class _Grasp:
    """One executed grasp: the first trial of its ``grasp_key``, and every task judged."""

    first: Trial
    judgements: dict[str, bool]
    trials: int = 1


@dataclass
class ModelCells:
    """One column group of one row: its three proportions, errors, and the paper's values."""

    stable: Proportion
    handover_ok: Proportion
    tool_use_ok: Proportion
    errors: int
    paper: tuple[float, float, float] | None
    off_protocol: tuple[str, ...]
    # Planning-only trials (executor none): k planned a grasp, of n with a planning outcome.
    planned: Proportion = Proportion(0, 0)
    # Stable grasps the engine reported no finger contact for at the end: judged not
    # suitable ("no contact at the end"), counted here too so a reader sees them.
    no_contact: int = 0

    def get(self, measure: str) -> Proportion:
        """The proportion of a measure in :data:`MEASURES`."""
        value: Proportion = getattr(self, measure)
        return value


@dataclass
class TableOne:
    """Table I: ``rows[key][model]`` with key ``(class,)`` or ``(class, instance)``."""

    key_names: tuple[str, ...]
    rows: dict[tuple[str, ...], dict[str, ModelCells]]
    notes: list[str]


def _merge_grasps(trials: Iterable[Trial], notes: list[str]) -> list[_Grasp]:
    """Trials of the same grasp (baseline per task, reruns) as one grasp, judged for all."""
    grasps: dict[str, _Grasp] = {}
    for t in sorted(trials, key=lambda t: str(t.path)):
        g = grasps.get(t.grasp_key)
        if g is None:
            grasps[t.grasp_key] = _Grasp(t, dict(t.judgements))
            continue
        g.trials += 1
        if g.first.status == "error" and t.status != "error":
            # A rerun that got through replaces the error; its verdicts win.
            notes.append(
                f"{t.path} reruns {g.first.path}, which ended in an error; the rerun is counted"
            )
            g.first, g.judgements = t, {**g.judgements, **t.judgements}
            continue
        if (t.status, t.stable) != (g.first.status, g.first.stable):
            notes.append(
                f"{t.path} repeats the grasp of {g.first.path} with another outcome "
                f"({t.status}, stable={t.stable}); the first is counted"
            )
        for task, verdict in t.judgements.items():
            if g.judgements.setdefault(task, verdict) != verdict:
                notes.append(
                    f"{t.path}: {task} judged {verdict}, unlike the same grasp in "
                    f"{g.first.path}; the first is counted"
                )
    merged = sum(g.trials - 1 for g in grasps.values())
    if merged:
        notes.append(
            f"{merged} trials repeat another trial's grasp (the baseline run once per "
            f"task, or a rerun) and were counted once, with every task judged"
        )
    return list(grasps.values())


def _verdict(judgements: Mapping[str, bool], measure: str) -> bool | None:
    for task in MEASURE_TASKS[measure]:
        if task in judgements:
            return judgements[task]
    return None


def table_one(trials: Sequence[Trial], by_instance: bool = False, paper: str = "auto") -> TableOne:
    """Table I over ``trials``: rows per class (or class and instance), cells per column group.

    Stability is over the executed grasps with an outcome (status ok or no_grasp; a trial that
    ended in an error is counted apart, and so is one that only planned: ``executor: none``,
    status ``planned`` or ``no_grasp``, in :attr:`ModelCells.planned`); suitability over the
    stable grasps judged for that task.
    ``paper``: ``auto`` shows the paper's values for class rows whose trials follow the paper's
    protocol, ``show`` always, ``hide`` never.
    """
    notes: list[str] = []
    outside = [t for t in trials if t.column is None]
    for t in outside:
        notes.append(f"{t.path}: not in Table I: {t.column_note}")
    inside = [t for t in trials if t.column is not None]
    # A sweep with the exemplars' own objects and unseen ones shows them in rows apart.
    split = not by_instance and mixes_exemplar_objects(inside)
    grasps = _merge_grasps(inside, notes)
    groups: dict[tuple[str, ...], dict[str, list[_Grasp]]] = {}
    for g in grasps:
        t = g.first
        key: tuple[str, ...] = (t.object_class, t.instance) if by_instance else (t.object_class,)
        if split:
            key = (*key, OBJECT_KINDS[t.on_exemplar_object])
        groups.setdefault(key, {}).setdefault(str(t.column), []).append(g)
    rows: dict[tuple[str, ...], dict[str, ModelCells]] = {}
    for key in sorted(groups):
        rows[key] = {}
        for model in MODELS:
            gs = groups[key].get(model, [])
            planned = [g for g in gs if g.first.planned_only]
            done = [g for g in gs if g.first.status != "error" and g.first.executed]
            stable = [g for g in done if g.first.stable]
            cells: dict[str, Proportion] = {"stable": Proportion(len(stable), len(done))}
            for measure in ("handover_ok", "tool_use_ok"):
                verdicts = [v for g in stable if (v := _verdict(g.judgements, measure)) is not None]
                cells[measure] = Proportion(sum(verdicts), len(verdicts))
            off = tuple(sorted({r for g in gs for r in g.first.off_protocol}))
            values = PAPER_TABLE_I.get(key[0], {}).get(model)
            show = values is not None and not by_instance and paper != "hide"
            show = show and key[-1] != OBJECT_KINDS[True]  # the paper's objects were unseen
            show = show and (paper == "show" or (bool(gs) and not off))
            if values is not None and gs and off and paper == "auto" and not by_instance:
                notes.append(
                    f"{key[0]}, {MODEL_TITLES[model]}: the paper's values are not shown: "
                    f"{'; '.join(off)}"
                )
            rows[key][model] = ModelCells(
                stable=cells["stable"],
                handover_ok=cells["handover_ok"],
                tool_use_ok=cells["tool_use_ok"],
                errors=sum(g.first.status == "error" for g in gs),
                paper=values if show else None,
                off_protocol=off,
                planned=Proportion(sum(g.first.status == "planned" for g in planned), len(planned)),
                no_contact=sum(g.first.no_contact for g in stable),
            )
    n_planned = sum(g.first.planned_only for g in grasps)
    if n_planned:
        notes.append(
            f"{n_planned} trials only planned (executor none, or a capture): neither stable nor "
            "failed, they are in no percentage; each cell says how many planned a grasp"
        )
    n_none = sum(mc.no_contact for models in rows.values() for mc in models.values())
    if n_none:
        notes.append(
            f"{n_none} stable grasps ended with no finger contact reported by the engine: "
            "judged 'no contact at the end' (not suitable); each cell says how many"
        )
    names: tuple[str, ...] = ("class", "instance") if by_instance else ("class",)
    if split:
        names = (*names, "objects")
        notes.append(
            "rows 'exemplar's object' are the objects a task model was fitted on (its exemplar "
            "scene's instance), 'unseen' the others; the paper's values sit beside unseen rows"
        )
    return TableOne(names, rows, notes)


def table_one_markdown(table: TableOne) -> str:
    """Table I as Markdown: a cell is ``% [95 % interval] k/n``, then the paper's value."""
    head = [*table.key_names]
    for model in MODELS:
        head += [f"{MODEL_TITLES[model]}: {MEASURE_TITLES[m]}" for m in MEASURES]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, models in table.rows.items():
        cells = list(key)
        for model in MODELS:
            mc = models[model]
            for i, measure in enumerate(MEASURES):
                text = mc.get(measure).cell()
                if mc.paper is not None:
                    text += f" (paper {mc.paper[i]:.1f})"
                if measure == "stable" and mc.errors:
                    text += f", {mc.errors} errors"
                if measure == "stable" and mc.planned.n:
                    text += f", {planned_text(mc.planned)}"
                if measure != "stable" and mc.no_contact:
                    text += f", {mc.no_contact} no contact at the end"
                cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def planned_text(planned: Proportion) -> str:
    """``5 planned, not executed (4 with a grasp, 1 without)``."""
    return (
        f"{planned.n} planned, not executed ({planned.k} with a grasp, "
        f"{planned.n - planned.k} without)"
    )


def table_one_records(table: TableOne, name: str) -> list[dict[str, Any]]:
    """One record per cell (the CSV and JSON form): counts, percentage, interval, paper."""
    out: list[dict[str, Any]] = []
    for key, models in table.rows.items():
        named = dict(zip(table.key_names, key, strict=True))
        for model in MODELS:
            mc = models[model]
            for i, measure in enumerate(MEASURES):
                p = mc.get(measure)
                lo, hi = p.interval_percent or (None, None)
                out.append(
                    {
                        "table": name,
                        "class": key[0],
                        "instance": named.get("instance", ""),
                        "objects": named.get("objects", ""),
                        "model": model,
                        "measure": measure,
                        "k": p.k,
                        "n": p.n,
                        "percent": _round(p.percent),
                        "ci95_low": _round(lo),
                        "ci95_high": _round(hi),
                        "paper_percent": None if mc.paper is None else mc.paper[i],
                        "errors": mc.errors,
                        "planned": mc.planned.n,
                        "planned_with_grasp": mc.planned.k,
                        "no_contact": mc.no_contact,
                    }
                )
    return out


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 2)


# ---------------------------------------------------------------------------------------------
# The grouped table (--by)
# ---------------------------------------------------------------------------------------------

GROUP_KEYS: dict[str, Callable[[Trial, str], str]] = {
    "object": lambda t, task: t.object_class,
    "instance": lambda t, task: t.instance,
    "task": lambda t, task: task,
    "sim": lambda t, task: t.sim,
    "fusion": lambda t, task: t.fusion,
    "gripper": lambda t, task: t.gripper,
    "keypoints": lambda t, task: t.keypoints,
    "model": lambda t, task: t.column or "-",
    "objects": lambda t, task: OBJECT_KINDS[t.on_exemplar_object],
}


@dataclass
class Row:
    """Counts for one group of trials of the grouped table."""

    key: tuple[str, ...]
    trials: int = 0
    stable: int = 0
    suitable: int = 0
    judged: int = 0
    no_grasp: int = 0
    failed: int = 0
    errors: int = 0
    planned: int = 0  # planning-only trials with a planning outcome (not executed)
    planned_with_grasp: int = 0
    no_contact: int = 0  # stable, but no engine contact at the end (judged not suitable)
    wall_s: list[float] = field(default_factory=list)

    def add(self, trial: Trial, task: str, judgements: Mapping[str, bool]) -> None:
        """Count one grasp (its first trial and every verdict), judged for ``task``."""
        self.trials += 1
        self.wall_s.append(trial.wall_s)
        if trial.status == "error":
            self.errors += 1
            return
        if trial.planned_only:
            self.planned += 1
            self.planned_with_grasp += int(trial.status == "planned")
            return
        if trial.status == "no_grasp":
            self.no_grasp += 1
            return
        self.failed += int(trial.failed)
        if trial.stable:
            self.stable += 1
            self.no_contact += int(trial.no_contact)
            if task in judgements:
                self.judged += 1
                self.suitable += int(judgements[task])

    @property
    def stability(self) -> Proportion:
        """Stable among the executed trials with an outcome (errors and planning-only trials
        apart)."""
        return Proportion(self.stable, self.trials - self.errors - self.planned)

    @property
    def suitability(self) -> Proportion:
        """Suitable among the stable trials judged."""
        return Proportion(self.suitable, self.judged)


def group_rows(trials: Iterable[Trial], by: Sequence[str]) -> tuple[list[Row], list[str]]:
    """Rows grouped by the ``by`` keys of :data:`GROUP_KEYS`, and notes on merged trials.

    Trials of the same grasp count once, as in Table I. With ``task`` among the keys, a grasp
    judged for several tasks counts once under each; otherwise once, judged for its own task.
    """
    notes: list[str] = []
    rows: dict[tuple[str, ...], Row] = {}
    for g in _merge_grasps(trials, notes):
        t = g.first
        tasks = (sorted(g.judgements) or [t.task]) if "task" in by else [t.task]
        for task in tasks:
            key = tuple(GROUP_KEYS[k](t, task) for k in by)
            rows.setdefault(key, Row(key)).add(t, task, g.judgements)
    return [rows[k] for k in sorted(rows)], notes


def rows_markdown(rows: Sequence[Row], by: Sequence[str]) -> str:
    """The grouped table as Markdown; suitability is a percentage of the judged stable grasps."""
    head = [
        *by,
        "trials",
        "stable %",
        "task-suitable % of stable",
        "no grasp",
        "failed",
        "errors",
        "planned, not executed (with a grasp)",
        "no contact at the end",
        "wall s/trial",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        wall = sum(r.wall_s) / len(r.wall_s) if r.wall_s else 0.0
        cells = [
            *r.key,
            str(r.trials),
            r.stability.cell(),
            r.suitability.cell(),
            str(r.no_grasp),
            str(r.failed),
            str(r.errors),
            f"{r.planned} ({r.planned_with_grasp})",
            str(r.no_contact),
            f"{wall:.2f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rows_records(rows: Sequence[Row], by: Sequence[str]) -> list[dict[str, Any]]:
    """One record per row (the CSV and JSON form of the grouped table)."""
    out = []
    for r in rows:
        rec: dict[str, Any] = dict(zip(by, r.key, strict=True))
        keys = ("trials", "stable", "suitable", "judged", "no_grasp", "failed", "errors")
        for k in (*keys, "planned", "planned_with_grasp", "no_contact"):
            rec[k] = getattr(r, k)
        for name, p in (("stable", r.stability), ("suitable", r.suitability)):
            lo, hi = p.interval_percent or (None, None)
            rec |= {
                f"{name}_percent": _round(p.percent),
                f"{name}_ci95_low": _round(lo),
                f"{name}_ci95_high": _round(hi),
            }
        rec["wall_s_mean"] = _round(sum(r.wall_s) / len(r.wall_s)) if r.wall_s else None
        out.append(rec)
    return out


# ---------------------------------------------------------------------------------------------
# Chart
# ---------------------------------------------------------------------------------------------

MODEL_COLOURS = {"baseline": "#7f7f7f", "handover": "#1f77b4", "tool_use": "#d62728"}


def _empty_label(mc: ModelCells) -> str:
    """Why a bar of the chart is empty."""
    if mc.stable.n == 0:
        if mc.planned.n:  # planned, never executed: no stability to draw
            return f"{mc.planned.n}\nplanned"
        return f"{mc.errors}\nerrors" if mc.errors else "no\ntrials"
    return "none\nstable" if mc.stable.k == 0 else "not\njudged"


def chart(table: TableOne, path: Path, title: str, subtitle: str = "") -> None:
    """Bar chart of Table I: one panel per measure, classes along x, one bar per column group
    with its Wilson 95 % interval as an error bar and ``k/n`` above it, the paper's values as
    yellow diamonds. Drawn on a bare Agg canvas: no pyplot state, no display needed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    keys = list(table.rows)
    fig = Figure(figsize=(max(8.0, 2.0 * len(keys) + 1.5), 10.0), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(MEASURES), 1, sharex=True)
    width = 0.27
    for ax, measure in zip(axes, MEASURES, strict=True):
        for j, model in enumerate(MODELS):
            for i, key in enumerate(keys):
                mc = table.rows[key][model]
                prop = mc.get(measure)
                x = i + (j - 1) * width
                paper = None if mc.paper is None else mc.paper[MEASURES.index(measure)]
                if paper is not None:  # drawn over an empty bar too: what the paper found there
                    ax.plot(
                        x,
                        paper,
                        marker="D",
                        markersize=6,
                        color="black",
                        zorder=3,
                        markerfacecolor="yellow",
                        linestyle="none",
                    )
                if prop.n == 0:
                    ax.text(
                        x,
                        1.5,
                        _empty_label(mc),
                        ha="center",
                        va="bottom",
                        fontsize=6.5,
                        color="#b22222" if mc.errors and not mc.stable.n else "#666666",
                    )
                    continue
                pct = prop.percent or 0.0
                lo, hi = prop.interval_percent or (pct, pct)
                err = [[max(0.0, pct - lo)], [max(0.0, hi - pct)]]
                ax.bar(
                    x,
                    pct,
                    width * 0.9,
                    color=MODEL_COLOURS[model],
                    yerr=err,
                    capsize=3,
                    error_kw={"elinewidth": 1.0, "ecolor": "black"},
                )
                label_y = hi + 1.5
                if paper is not None and paper > hi - 6:
                    label_y = max(label_y, paper + 4.0)  # above the diamond, not under it
                label = f"{prop.k}/{prop.n}"
                if measure == "stable" and mc.errors:
                    label += f"\n+{mc.errors} err"
                ax.text(x, label_y, label, ha="center", va="bottom", fontsize=7)
        ax.set_xlim(-0.5, len(keys) - 0.5)
        ax.set_ylim(0, 114)
        ax.set_yticks(range(0, 101, 25))
        ax.set_ylabel(MEASURE_TITLES[measure])
        ax.grid(axis="y", alpha=0.3)
        ax.set_axisbelow(True)
        for i in range(1, len(keys)):
            ax.axvline(i - 0.5, color="#cccccc", linewidth=0.8)
    axes[-1].set_xticks(range(len(keys)), [" / ".join(k) for k in keys], fontsize=10)
    handles: list[Any] = [Patch(color=MODEL_COLOURS[m], label=MODEL_TITLES[m]) for m in MODELS]
    handles.append(
        Line2D(
            [],
            [],
            marker="D",
            color="black",
            markerfacecolor="yellow",
            linestyle="none",
            label="paper (real robot)",
        )
    )
    handles.append(Line2D([], [], color="black", label="Wilson 95 % interval"))
    fig.suptitle(title, fontsize=13)
    top = 0.935 if subtitle else 0.955
    if subtitle:
        fig.text(0.5, 0.948, subtitle, ha="center", fontsize=9, color="#333333")
    fig.legend(
        handles=handles,
        loc="upper center",
        ncol=5,
        fontsize=9,
        frameon=False,
        bbox_to_anchor=(0.5, top),
    )
    fig.tight_layout(rect=(0, 0, 1, top - 0.025))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_atomic(path, buf.getvalue())


# ---------------------------------------------------------------------------------------------
# Output and the console script
# ---------------------------------------------------------------------------------------------


def _csv(records: Sequence[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    if records:
        writer = csv.DictWriter(buf, fieldnames=list(records[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in r.items()} for r in records)
    return buf.getvalue()


def error_groups(trials: Iterable[Trial]) -> dict[str, list[Trial]]:
    """Trials with status error, grouped by stage and message (the first 200 characters)."""
    groups: dict[str, list[Trial]] = {}
    for t in trials:
        if t.status == "error":
            groups.setdefault(t.error[:200], []).append(t)
    return dict(sorted(groups.items(), key=lambda kv: -len(kv[1])))


def _problems_markdown(result: Scan, notes: Sequence[str]) -> str:
    lines = [f"{result.summary()}."]
    errors = error_groups(result.trials)
    if errors:
        total = sum(len(ts) for ts in errors.values())
        lines += ["", f"{total} trials ended in an error (in no percentage):", ""]
        for reason, ts in errors.items():
            folders = ", ".join(str(t.path.parent) for t in ts)
            lines.append(f"- {len(ts)} x {reason}: {folders}")
    if result.problems:
        lines += ["", "Trials without a usable result:", ""]
        lines += [f"- {p.kind}: {p.path}: {p.reason}" for p in result.problems]
    if notes:
        lines += ["", "Notes:", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``taskgrasp-report`` (every option is documented in docs/report.md)."""
    parser = argparse.ArgumentParser(
        prog="taskgrasp-report",
        description="Table I of the paper, with Wilson 95 %% intervals, from result.json files.",
        epilog="Exit codes: 0 every result found was read; 1 some result.json is damaged or "
        "missing (the rest is reported); 2 bad arguments. See docs/report.md.",
    )
    parser.add_argument(
        "paths", nargs="+", type=Path, help="result.json files or run/sweep folders"
    )
    parser.add_argument(
        "--by",
        default=None,
        help="instead of Table I, a table grouped by these "
        f"comma-separated keys from {sorted(GROUP_KEYS)}",
    )
    parser.add_argument(
        "--md", type=Path, metavar="FILE", help="write the Markdown here, not stdout"
    )
    parser.add_argument("--csv", type=Path, metavar="FILE", help="write every cell as a CSV row")
    parser.add_argument(
        "--chart", type=Path, metavar="FILE", help="write a bar chart PNG of Table I"
    )
    parser.add_argument("--json", action="store_true", help="print the cells as JSON, not Markdown")
    parser.add_argument(
        "--paper",
        choices=("auto", "show", "hide"),
        default="auto",
        help="the paper's values: auto (where the trials follow the paper's protocol), show, hide",
    )
    parser.add_argument(
        "--no-instances", action="store_true", help="leave out the per-instance tables"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console script: ``taskgrasp-report [options] PATH...`` (docs/report.md)."""
    args = build_parser().parse_args(argv)  # exits 2 on bad arguments
    by = [k.strip() for k in (args.by or "").split(",") if k.strip()]
    unknown = [k for k in by if k not in GROUP_KEYS]
    if args.by is not None and (unknown or not by):
        print(
            f"taskgrasp-report: --by: unknown key(s) {unknown}; valid: {sorted(GROUP_KEYS)}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    try:
        result = scan(args.paths)
    except FileNotFoundError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE

    classes = table_one(result.trials, paper=args.paper)
    instances = table_one(result.trials, by_instance=True, paper=args.paper)
    if by:
        rows, notes = group_rows(result.trials, by)
        records = rows_records(rows, by)
        body = f"## Trials by {', '.join(by)}\n\n{rows_markdown(rows, by)}"
    else:
        records = table_one_records(classes, "class")
        body = f"## Table I (per class)\n\n{table_one_markdown(classes)}"
        if not args.no_instances:
            records += table_one_records(instances, "instance")
            body += f"\n\n## Table I per instance\n\n{table_one_markdown(instances)}"
        notes = classes.notes
    legend = (
        "Cells: percentage [Wilson 95 % interval] k/n; suitability is a percentage of the "
        "stable grasps judged for the task. Errors are counted apart, and so are trials that "
        "only planned (executor none)."
    )
    markdown = f"{body}\n\n{legend}\n\n{_problems_markdown(result, notes)}\n"
    try:
        if args.md:
            write_atomic(args.md, markdown.encode())
        if args.csv:
            write_atomic(args.csv, _csv(records).encode())
        if args.chart:
            n = sum(mc.stable.n for models in classes.rows.values() for mc in models.values())
            errors = sum(len(ts) for ts in error_groups(result.trials).values())
            subtitle = (
                f"{result.summary()}; {errors} ended in an error" if errors else result.summary()
            )
            chart(
                classes, args.chart, f"Table I in simulation: {n} grasps with an outcome", subtitle
            )
    except OSError as exc:
        print(f"taskgrasp-report: cannot write {exc.filename}: {exc.strerror}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        problems = [
            {"kind": p.kind, "path": str(p.path), "reason": p.reason} for p in result.problems
        ]
        print(
            json.dumps(
                {
                    "summary": result.summary(),
                    "cells": records,
                    "problems": problems,
                    "notes": notes,
                },
                indent=2,
            )
        )
    elif not args.md:
        print(markdown, end="")
    print(f"taskgrasp-report: {result.summary()}", file=sys.stderr)
    for reason, ts in error_groups(result.trials).items():
        print(f"taskgrasp-report: {len(ts)} trials ended in an error: {reason}", file=sys.stderr)
    for p in result.problems[:STDERR_PROBLEMS]:
        print(f"taskgrasp-report: {p.kind}: {p.path}: {p.reason}", file=sys.stderr)
    if len(result.problems) > STDERR_PROBLEMS:
        more = len(result.problems) - STDERR_PROBLEMS
        print(
            f"taskgrasp-report: ... and {more} more (all in the Markdown and --json)",
            file=sys.stderr,
        )
    return EXIT_INCOMPLETE if result.problems or not result.trials else EXIT_OK
