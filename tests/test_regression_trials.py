"""Regression trials: real trials on both engines whose verdicts must not change.

Each row of ``tests/regression_trials.yaml`` is one trial (class, task, engine, seed; the
``canonical_1`` instance, ``+experiment=smoke``): it must end as recorded (stable,
task-suitable, the fingers on the recorded parts). A dependency or code change that breaks
grasping turns these red; a change that moves a verdict on purpose rewrites the table
(``python tests/regression.py --write``) in the same commit, with the reason.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from regression import INSTANCE, Runner, Verdict, load_table

ROWS = load_table()


@pytest.fixture(scope="module")
def runner() -> Runner:
    return Runner()


def test_the_table_covers_every_class_task_and_engine() -> None:
    from regression import CLASSES, ENGINES, tasks

    want = {(s, c, t) for s in ENGINES for c in CLASSES for t in tasks(c)}
    assert {(r["sim"], r["object"], r["task"]) for r in ROWS} == want


def _id(r: dict) -> str:
    return f"{r['sim']}-{r['object']}-{r.get('instance', INSTANCE)}-{r['task']}-s{r['seed']}"


@pytest.mark.parametrize("row", ROWS, ids=[_id(r) for r in ROWS])
def test_trial_ends_as_recorded(row: dict, runner: Runner, tmp_path: Path) -> None:
    instance = row.get("instance", INSTANCE)
    got = runner.run(row["sim"], row["object"], row["task"], row["seed"], tmp_path, instance)
    assert isinstance(got, Verdict) and got.status == "ok", got
    expected = (row["stable"], row["suitable"], tuple(row["parts"]))
    assert (got.stable, got.suitable, got.parts) == expected, (
        f"raised {got.raise_cm} cm; the table says stable={row['stable']}, "
        f"suitable={row['suitable']}, parts={row['parts']}"
    )
