"""``taskgrasp-report``: a table of outcomes over the result.json files of runs and sweeps.

Rows group trials by object class, task, simulator and fusion (configurable); columns are the
paper's Table I measures: the share of trials with a stable grasp, and the share of stable
grasps that suit the task. Unreadable or foreign JSON files are counted and skipped, so one
damaged run does not hide the others.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

GROUP_KEYS: dict[str, Any] = {
    "object": lambda r: r["object"]["class"],
    "instance": lambda r: r["object"]["instance"],
    "task": lambda r: r["task"],
    "sim": lambda r: r["sim"],
    "fusion": lambda r: r["fusion"],
    "gripper": lambda r: r["gripper"],
    "keypoints": lambda r: r["keypoints_detector"],
}


@dataclass
class Row:
    """Counts for one group of trials."""

    key: tuple[str, ...]
    trials: int = 0
    stable: int = 0
    suitable: int = 0
    judged: int = 0
    no_grasp: int = 0
    failed: int = 0
    errors: int = 0
    wall_s: list[float] = field(default_factory=list)

    def add(self, result: dict[str, Any]) -> None:
        """Count one result.json."""
        self.trials += 1
        self.wall_s.append(float(sum(result.get("timings_s", {}).values())))
        status = result.get("status")
        if status == "error":
            self.errors += 1
            return
        if status == "no_grasp":
            self.no_grasp += 1
            return
        ex = result.get("execution") or {}
        if ex.get("failed"):
            self.failed += 1
        if ex.get("stable"):
            self.stable += 1
            if result.get("task_suitable") is not None:
                self.judged += 1
                self.suitable += int(bool(result["task_suitable"]))


def find_results(paths: Iterable[Path]) -> list[Path]:
    """Every result.json under the given files or folders, sorted."""
    out: list[Path] = []
    for p in paths:
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            out.extend(sorted(p.rglob("result.json")))
        else:
            raise FileNotFoundError(f"taskgrasp-report: no such file or folder: {p}")
    return out


def summarise(files: Iterable[Path], by: Sequence[str]) -> tuple[list[Row], list[str]]:
    """Rows grouped by the ``by`` keys, and the files that could not be read."""
    rows: dict[tuple[str, ...], Row] = {}
    skipped: list[str] = []
    for f in files:
        try:
            result = json.loads(f.read_text())
            key = tuple(str(GROUP_KEYS[k](result)) for k in by)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            skipped.append(f"{f}: {type(exc).__name__}: {exc}")
            continue
        rows.setdefault(key, Row(key)).add(result)
    return [rows[k] for k in sorted(rows)], skipped


def _pct(num: int, den: int) -> str:
    return "-" if den == 0 else f"{100.0 * num / den:.1f}"


def markdown(rows: Sequence[Row], by: Sequence[str]) -> str:
    """The table as Markdown. Suitability is a percentage of the judged stable grasps."""
    head = [*by, "trials", "stable %", "task-suitable % of stable", "no grasp", "failed", "errors",
            "wall s/trial"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        wall = sum(r.wall_s) / len(r.wall_s) if r.wall_s else 0.0
        cells = [*r.key, str(r.trials), _pct(r.stable, r.trials), _pct(r.suitable, r.judged),
                 str(r.no_grasp), str(r.failed), str(r.errors), f"{wall:.2f}"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Console script: ``taskgrasp-report [--by object,task] PATH...``."""
    parser = argparse.ArgumentParser(prog="taskgrasp-report", description=__doc__)
    parser.add_argument("paths", nargs="+", type=Path, help="result.json files or run folders")
    parser.add_argument(
        "--by",
        default="object,task,sim,fusion",
        help=f"comma-separated grouping keys from {sorted(GROUP_KEYS)}",
    )
    parser.add_argument("--json", action="store_true", help="print rows as JSON")
    args = parser.parse_args(argv)
    by = [k.strip() for k in args.by.split(",") if k.strip()]
    unknown = [k for k in by if k not in GROUP_KEYS]
    if unknown:
        print(
            f"taskgrasp-report: --by: unknown key(s) {unknown}; valid: {sorted(GROUP_KEYS)}",
            file=sys.stderr,
        )
        return 2
    try:
        files = find_results(args.paths)
    except FileNotFoundError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    rows, skipped = summarise(files, by)
    if args.json:
        print(json.dumps([{**dict(zip(by, r.key, strict=True)), **{
            k: getattr(r, k) for k in ("trials", "stable", "suitable", "judged", "no_grasp",
                                       "failed", "errors")}} for r in rows], indent=2))  # fmt: skip
    else:
        print(markdown(rows, by))
    for s in skipped:
        print(f"skipped {s}", file=sys.stderr)
    return 0 if rows else 1
