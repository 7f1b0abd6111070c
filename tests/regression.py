"""The regression trials: a fixed set of real trials whose verdicts are recorded in
``tests/regression_trials.yaml`` and asserted by ``tests/test_regression_trials.py``.

One trial per class and task on each engine, on ``canonical_1`` (not the exemplars'
``canonical_0``; a row's ``instance`` names another where no seed of 0-9 held there),
with ``+experiment=smoke`` (the paper's protocol: lift 10 cm, hold 10 s; one refinement
iteration and 480 x 270 images keep a trial at a few seconds). Each row
records the verdict (stable, task-suitable) and the parts the fingers touched at the end;
``seed`` is the first of 0-9 whose trial held and suited its task when the row was written,
so a row that turns red means grasping changed.

Rewrite the table after a change that moves verdicts on purpose, and say why in the commit:

    .venv/bin/python tests/regression.py --write       # runs every trial (a few minutes)
    .venv/bin/python tests/regression.py --search      # also looks for new seeds (0-9 on
                                                       # canonical_1, then canonical_2)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

TABLE = Path(__file__).with_name("regression_trials.yaml")
INSTANCE = "canonical_1"
SEARCH_INSTANCES = ("canonical_1", "canonical_2")  # never canonical_0, the exemplars' object
CLASSES = ("brush", "cup", "dustpan", "hammer", "screwdriver", "spoon")
ENGINES = ("mujoco", "pybullet")
OUTPUTS_OFF = ("output.scene_png=false", "output.cloud_ply=false", "output.candidates_png=false")


def tasks(cls: str) -> tuple[str, str]:
    """The two tasks of a class (a cup's tool use is pour)."""
    return ("handover", "pour") if cls == "cup" else ("handover", "tool_use")


@dataclass(frozen=True)
class Verdict:
    status: str
    stable: bool
    suitable: bool
    parts: tuple[str, ...]
    raise_cm: float

    @property
    def good(self) -> bool:
        return self.status == "ok" and self.stable and self.suitable


def overrides(sim: str, cls: str, task: str, seed: int, instance: str = INSTANCE) -> list[str]:
    return [
        "+experiment=smoke",
        f"+sim={sim}",
        f"object={cls}",
        f"object.instance={instance}",
        f"task={task}",
        f"seed={seed}",
        *OUTPUTS_OFF,
    ]


class Runner:
    """Runs trials in this process (plugins discovered once)."""

    def __init__(self) -> None:
        from taskgrasp_core.config import register_schemas
        from taskgrasp_core.plugins import build_registry, discover

        register_schemas()
        self.pm, infos = discover()
        self.registry = build_registry(self.pm, infos)

    def run(
        self, sim: str, cls: str, task: str, seed: int, run_dir: Path, instance: str = INSTANCE
    ) -> Verdict:
        from hydra import compose, initialize_config_module

        from taskgrasp_core.config import unpack, with_default_selection
        from taskgrasp_core.pipeline import run_trial

        with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
            cfg = compose(
                config_name="config",
                overrides=with_default_selection(overrides(sim, cls, task, seed, instance)),
            )
        run_trial(unpack(cfg), self.registry, self.pm, run_dir)
        result = json.loads((run_dir / "result.json").read_text())
        ex = result.get("execution") or {}
        judged = (result.get("judgements") or {}).get(task) or {}
        return Verdict(
            status=str(result["status"]),
            stable=bool(ex.get("stable")),
            suitable=bool(result.get("task_suitable")),
            parts=tuple(sorted(set(judged.get("contact_parts") or ()))),
            raise_cm=round(100 * float(ex.get("final_height_m") or 0.0), 1),
        )


def load_table() -> list[dict[str, Any]]:
    rows = yaml.safe_load(TABLE.read_text())["trials"]
    return list(rows)


def _write(rows: list[dict[str, Any]]) -> None:
    head = (
        "# The regression trials' expected verdicts: written by `python tests/regression.py\n"
        "# --write` (see its docstring), asserted by tests/test_regression_trials.py. When a\n"
        "# verdict changes on purpose, rewrite this file in the same commit and say why.\n"
        "# MuJoCo's hammer held by its handle (tool use) held with no seed of 0-9 on\n"
        "# canonical_1 or canonical_2 (the handle slips out of the pads): its row records\n"
        "# that (the unseen-shapes issue is about such grasps).\n"
    )
    lines = [yaml.safe_dump(r, default_flow_style=True, sort_keys=False, width=200) for r in rows]
    TABLE.write_text(head + "trials:\n" + "".join(f"- {line}" for line in lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--write", action="store_true", help="rerun the table's trials, rewrite it")
    ap.add_argument("--search", action="store_true", help="look for the first good seed (0-9)")
    args = ap.parse_args(argv)
    old = {(r["sim"], r["object"], r["task"]): r for r in load_table()} if TABLE.exists() else {}
    runner = Runner()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for sim in ENGINES:
            for cls in CLASSES:
                for task in tasks(cls):
                    key = (sim, cls, task)
                    if args.search or key not in old:
                        tries = [(i, n) for i in SEARCH_INSTANCES for n in range(10)]
                    else:
                        tries = [(old[key].get("instance", INSTANCE), old[key]["seed"])]
                    verdict, seed, instance = None, 0, INSTANCE
                    for instance, seed in tries:
                        t0 = time.time()
                        d = Path(tmp) / f"{sim}_{cls}_{instance}_{task}_{seed}"
                        d.mkdir()
                        verdict = runner.run(sim, cls, task, seed, d, instance)
                        print(sim, cls, instance, task, seed, verdict, f"{time.time() - t0:.1f} s")
                        if verdict.good:
                            break
                    assert verdict is not None
                    row: dict[str, Any] = dict(sim=sim, object=cls, task=task, seed=seed)
                    if instance != INSTANCE:
                        row["instance"] = instance
                    row.update(
                        stable=verdict.stable, suitable=verdict.suitable, parts=list(verdict.parts)
                    )
                    rows.append(row)
    if args.write or args.search:
        _write(rows)
        print(f"wrote {TABLE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
