"""taskgrasp-report over small result.json files made in the test."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from taskgrasp_core.errors import InputError
from taskgrasp_core.files import write_atomic
from taskgrasp_core.report import (
    EXIT_INCOMPLETE,
    EXIT_OK,
    EXIT_USAGE,
    PAPER_TABLE_I,
    Z_95,
    DamagedResultError,
    Proportion,
    _empty_label,
    build_parser,
    group_rows,
    main,
    read_trial,
    scan,
    table_column,
    table_one,
    wilson_interval,
)


def _result(
    cls: str = "cup",
    *,
    status: str = "ok",
    stable: bool = True,
    task: str = "handover",
    suitable: bool | None = None,
    judgements: dict[str, bool | None] | None = None,
    constraints: str = "baseline",
    model: str | None = None,
    instance: str = "canonical_0",
    seed: int = 0,
    hold_time_s: float = 10.0,
    executor: str | None = None,
) -> dict[str, Any]:
    """A result.json as outputs.py writes it, reduced to the keys the report reads."""
    cons: dict[str, Any] = {"name": constraints}
    if constraints != "baseline":
        cons["model"] = model
    r: dict[str, Any] = {
        "schema_version": 1,
        "status": status,
        "object": {"class": cls, "instance": instance},
        "task": task,
        "sim": "mujoco",
        "fusion": "tsdf",
        "gripper": "panda",
        "keypoints_detector": "oracle",
        "execution": None if status != "ok" else {"stable": stable, "failed": False},
        "task_suitable": suitable,
        "error": "SimulationError: diverged" if status == "error" else None,
        "error_stage": "execution" if status == "error" else None,
        "timings_s": {"scene": 0.5, "execution": 0.5},
        "config": {
            "seed": seed,
            "object": {"name": cls, "instance": instance},
            "task": {"name": task},
            "constraints": cons,
            "execution": {"lift_height_m": 0.1, "hold_time_s": hold_time_s},
            "output": {"scene_png": False},
        },
    }
    if executor is not None:  # written since the source/executor split (schema 4)
        r["executor"] = executor
        r["config"]["executor"] = {"name": executor}
    if judgements is not None:
        r["judgements"] = {
            t: {"suitable": v, "reason": "test", "contact_parts": []} for t, v in judgements.items()
        }
    return r


def _write(root: Path, results: list[dict[str, Any]]) -> list[Path]:
    paths = []
    for i, r in enumerate(results):
        d = root / f"{i}_{r['object']['class']}"
        d.mkdir(parents=True)
        (d / "result.json").write_text(json.dumps(r))
        paths.append(d / "result.json")
    return paths


# --- Wilson interval --------------------------------------------------------------------------


def test_wilson_matches_hand_computed_values():
    # 8/10, z = 1.96: z² = 3.8415; centre = (8 + 1.9207) / 13.8415 = 0.71674;
    # half = 1.96 / 13.8415 * sqrt(8 * 2 / 10 + 0.9604) = 0.14160 * 1.60012 = 0.22658.
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=5e-4) and hi == pytest.approx(0.9433, abs=5e-4)
    # 0/n and n/n: the interval touches the bound and has width z² / (n + z²).
    z2 = Z_95**2
    assert wilson_interval(0, 10) == pytest.approx((0.0, z2 / (10 + z2)))
    assert wilson_interval(30, 30) == pytest.approx((1 - z2 / (30 + z2), 1.0))
    # Symmetric under k -> n - k, and narrower with more trials at the same rate.
    lo3, hi3 = wilson_interval(3, 10)
    lo7, hi7 = wilson_interval(7, 10)
    assert (lo3, hi3) == pytest.approx((1 - hi7, 1 - lo7))
    lo100, hi100 = wilson_interval(80, 100)
    assert hi100 - lo100 < hi - lo
    # The bounds at 0/n and n/n are exact, so a bar's error bar is never negative.
    assert all(
        wilson_interval(n, n)[1] == 1.0 and wilson_interval(0, n)[0] == 0.0 for n in range(1, 200)
    )
    assert all(
        wilson_interval(k, n)[0] <= k / n <= wilson_interval(k, n)[1]
        for n in range(1, 60)
        for k in range(n + 1)
    )
    for k, n in [(-1, 10), (11, 10), (0, 0)]:
        with pytest.raises(InputError, match="0 <= k <= n"):
            wilson_interval(k, n)


def test_proportion_cell_has_percentage_interval_and_counts():
    assert Proportion(8, 10).cell() == "80.0 [49.0, 94.3] 8/10"
    assert Proportion(0, 0).cell() == "-" and Proportion(0, 0).interval_percent is None


# --- Column mapping ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("constraints", "cls", "task", "column"),
    [
        ({"name": "baseline"}, "cup", "pour", "baseline"),
        ({"name": "task_model", "model": None}, "cup", "handover", "handover"),
        ({"name": "task_model", "model": None}, "cup", "pour", "tool_use"),
        ({"name": "task_model"}, "spoon", "tool_use", "tool_use"),
        # The paper ran the screwdriver's tool-use model on brushes: the model decides.
        ({"name": "task_model", "model": "screwdriver/tool_use"}, "brush", "handover", "tool_use"),
        ({"name": "task_model", "model": "hammer/hammering"}, "hammer", "hammering", None),
    ],
)
def test_table_column_follows_the_model_task(constraints, cls, task, column):
    got, note = table_column(constraints, cls, task)
    assert got == column
    assert (note == "") == (column is not None)


# --- Table I -----------------------------------------------------------------------------------


def test_table_one_counts_each_baseline_grasp_once_from_both_formats(tmp_path):
    """The old baseline sweep (one trial per task, same grasp) and the new one (one trial
    judged for both tasks) give the same cells."""
    old = [
        _result("cup", seed=0, task="handover", suitable=True),
        _result("cup", seed=0, task="tool_use", suitable=False),
        _result("cup", seed=1, task="handover", stable=False),
        _result("cup", seed=1, task="tool_use", stable=False),
        _result("cup", seed=2, task="handover", status="no_grasp"),
        _result("cup", seed=2, task="tool_use", status="no_grasp"),
    ]
    new = [
        _result("cup", seed=0, judgements={"handover": True, "pour": False}),
        _result("cup", seed=1, stable=False, judgements={}),
        _result("cup", seed=2, status="no_grasp", judgements={}),
    ]
    for name, results in (("old", old), ("new", new)):
        trials = [read_trial(p) for p in _write(tmp_path / name, results)]
        cells = table_one(trials).rows[("cup",)]["baseline"]
        assert (cells.stable.k, cells.stable.n) == (1, 3), name
        assert (cells.handover_ok.k, cells.handover_ok.n) == (1, 1), name
        assert (cells.tool_use_ok.k, cells.tool_use_ok.n) == (0, 1), name
        assert cells.paper == PAPER_TABLE_I["cup"]["baseline"]


def test_table_one_puts_task_models_in_their_columns_and_errors_apart(tmp_path):
    results = [
        _result("spoon", constraints="task_model", task="handover", seed=0,
                judgements={"handover": True, "tool_use": False}),
        _result("spoon", constraints="task_model", task="handover", seed=1,
                judgements={"handover": False, "tool_use": True}),
        _result("spoon", constraints="task_model", task="tool_use", seed=0,
                judgements={"handover": False, "tool_use": True}),
        _result("spoon", constraints="task_model", task="tool_use", status="error", seed=1),
    ]  # fmt: skip
    trials = [read_trial(p) for p in _write(tmp_path, results)]
    row = table_one(trials).rows[("spoon",)]
    assert (row["handover"].stable.n, row["handover"].handover_ok.k) == (2, 1)
    assert (row["tool_use"].stable.k, row["tool_use"].stable.n, row["tool_use"].errors) == (1, 1, 1)
    assert (row["tool_use"].tool_use_ok.k, row["tool_use"].tool_use_ok.n) == (1, 1)
    assert row["baseline"].stable.n == 0 and row["baseline"].paper is None


def test_planned_trials_are_neither_stable_nor_failed(tmp_path, capsys):
    """Trials that plan without executing (executor none) are counted apart with their
    planning outcome; they change no stability, in Table I or in --by."""
    executed = [
        _result("cup", seed=0, executor="simulator"),
        _result("cup", seed=1),  # an older result.json without "executor": executed
        _result("cup", seed=2, stable=False, executor="simulator"),
        _result("cup", seed=3, status="no_grasp", executor="simulator"),
    ]
    planned = [
        *(_result("cup", seed=10 + i, status="planned", executor="none") for i in range(3)),
        _result("cup", seed=13, status="no_grasp", executor="none"),
    ]
    scanned = scan([tmp_path / "runs"]) if _write(tmp_path / "runs", executed + planned) else None
    assert scanned is not None and not scanned.problems and len(scanned.trials) == 8
    cells = table_one(scanned.trials).rows[("cup",)]["baseline"]
    assert (cells.stable.k, cells.stable.n) == (2, 4)  # as without the planned trials
    assert (cells.planned.k, cells.planned.n, cells.errors) == (3, 4, 0)
    (row,), _ = group_rows(scanned.trials, ["object"])
    assert (row.stability.k, row.stability.n, row.no_grasp, row.failed) == (2, 4, 1, 0)
    assert (row.planned, row.planned_with_grasp) == (4, 3)

    # Planned trials alone: no stability at all, never 0 %.
    only = table_one([read_trial(p) for p in _write(tmp_path / "only", planned)])
    mc = only.rows[("cup",)]["baseline"]
    assert mc.stable.n == 0 and mc.stable.cell() == "-"
    assert _empty_label(mc) == "4\nplanned"
    assert any("4 trials only planned" in n for n in only.notes)
    assert main([str(tmp_path / "only"), "--no-instances"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "| cup | - (paper 80.0), 4 planned, not executed (3 with a grasp, 1 without) |" in out
    assert "0.0 [" not in out.split("## Table I (per class)")[1].split("Cells:")[0]
    assert main([str(tmp_path / "only"), "--by", "object"]) == EXIT_OK
    assert "| cup | 4 | - | - | 0 | 0 | 0 | 4 (3) |" in capsys.readouterr().out


def test_a_planned_trial_with_an_execution_is_damaged(tmp_path):
    r = _result("cup", status="planned", executor="none")
    r["execution"] = {"stable": True, "failed": False}
    with pytest.raises(DamagedResultError, match="expected null in a trial with status planned"):
        read_trial(_write(tmp_path, [r])[0])


def test_paper_values_only_for_the_papers_protocol(tmp_path):
    results = [_result("cup", hold_time_s=5.0), _result("spoon"), _result("hammer")]
    trials = [read_trial(p) for p in _write(tmp_path, results)]
    table = table_one(trials)
    assert table.rows[("cup",)]["baseline"].paper is None
    assert table.rows[("spoon",)]["baseline"].paper == PAPER_TABLE_I["spoon"]["baseline"]
    assert table.rows[("hammer",)]["baseline"].paper is None
    assert any("hold_time_s=5.0" in n for n in table.notes)
    assert table_one(trials, paper="show").rows[("cup",)]["baseline"].paper is not None
    assert table_one(trials, paper="hide").rows[("spoon",)]["baseline"].paper is None


def test_per_instance_rows(tmp_path):
    results = [_result("cup", instance=f"canonical_{i}", stable=i != 1) for i in range(3)]
    trials = [read_trial(p) for p in _write(tmp_path, results)]
    rows = table_one(trials, by_instance=True).rows
    assert list(rows) == [("cup", f"canonical_{i}") for i in range(3)]
    assert [rows[k]["baseline"].stable.k for k in rows] == [1, 0, 1]


# --- Damaged and missing -----------------------------------------------------------------------


def _set(path: str, value: Any) -> Any:
    """A change to a good result: the dotted key ``path`` set to ``value`` (deleted: ...)."""

    def change(r: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = r
        for k in parents:
            node = node[k]
        if value is ...:
            del node[last]
        else:
            node[last] = value

    return change


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        ('{"status": "ok", "object": {"cl', "not valid JSON (truncated?)"),
        ("[1, 2]", "expected a JSON object, got list"),
        (_set("timings_s", None), "timings_s: expected dict, got null"),
        (_set("status", ...), "missing key status"),
        (_set("status", "done"), "status: expected one of"),
        (_set("object", "cup"), "object: expected dict, got str"),
        (_set("execution.stable", "yes"), 'execution.stable: expected bool, got str "yes"'),
        (_set("execution", None), "execution: null in a trial with status ok"),
        (
            _set("judgements", {"handover": {"suitable": 1}}),
            "judgements.handover.suitable: expected bool or null, got int",
        ),
        (_set("timings_s.scene", float("nan")), "timings_s.scene: not a finite number"),
        (_set("config.constraints", ...), "missing key config.constraints"),
    ],
)
def test_damaged_files_name_the_reason(tmp_path, damage, reason):
    path = tmp_path / "result.json"
    if isinstance(damage, str):
        path.write_text(damage)
    else:
        r = _result()
        damage(r)
        path.write_text(json.dumps(r))
    with pytest.raises(DamagedResultError, match=re.escape(reason)):
        read_trial(path)


def _job(root: Path, i: int, overrides: list[str], result: dict[str, Any] | None) -> Path:
    d = root / f"{i}_job"
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    if result is not None:
        (d / "result.json").write_text(json.dumps(result))
    return d


def test_scan_lists_damaged_and_missing_and_counts_the_rest(tmp_path):
    sweep = tmp_path / "sweep"
    # multirun.yaml of a 4-job sweep (seed=0,1 x object=cup,spoon) as Hydra writes it.
    sweep.mkdir()
    (sweep / "multirun.yaml").write_text(yaml.safe_dump({"hydra": {
        "sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
                    "params": {"object": "cup,spoon"}},
        "overrides": {"task": ["seed=0,1"]},
    }}))  # fmt: skip
    _job(sweep, 0, ["object=cup", "seed=0"], _result("cup"))
    bad = _job(sweep, 1, ["object=cup", "seed=1"], None)
    (bad / "result.json").write_text(json.dumps({**_result("cup"), "timings_s": None}))
    crashed = _job(sweep, 2, ["object=spoon", "seed=0"], None)
    # object=spoon seed=1 never started: no folder.
    result = scan([sweep])
    assert len(result.trials) == 1
    assert [(p.kind, p.path) for p in result.damaged] == [("damaged", bad / "result.json")]
    missing = sorted(p.reason for p in result.missing)
    assert len(missing) == 2
    assert any(str(crashed.name) in str(p.path) for p in result.missing)
    assert any("never started" in m and "object=spoon seed=1" in m for m in missing)
    assert result.summary() == "1 of 4 trials have results (1 damaged, 2 missing)"


def test_scan_without_multirun_yaml_trusts_the_folders(tmp_path):
    _job(tmp_path, 0, ["seed=0"], _result())
    _job(tmp_path, 1, ["seed=1"], None)
    result = scan([tmp_path])
    assert result.summary() == "1 of 2 trials have results (0 damaged, 1 missing)"


# --- Grouped table (--by) ----------------------------------------------------------------------


def test_group_rows_counts_each_grasp_once_per_judged_task(tmp_path):
    results = [
        _result("cup", judgements={"handover": True, "pour": False}),
        _result("cup", seed=1, stable=False, judgements={"handover": None}),
        _result("cup", seed=2, status="error"),
        # The old baseline sweep: the same grasp once per task, each judged for its own.
        _result("spoon", task="handover", suitable=True),
        _result("spoon", task="tool_use", suitable=False),
    ]
    trials = [read_trial(p) for p in _write(tmp_path, results)]
    rows, notes = group_rows(trials, ["object", "task"])
    by_task = {r.key: r for r in rows}
    assert set(by_task) == {("cup", "handover"), ("cup", "pour"), ("spoon", "handover"),
                            ("spoon", "tool_use")}  # fmt: skip
    hand = by_task[("cup", "handover")]
    assert (hand.trials, hand.stable, hand.judged, hand.suitable) == (3, 1, 1, 1)
    assert (hand.stability.k, hand.stability.n) == (1, 2)  # the error is not a grasp outcome
    assert by_task[("cup", "pour")].suitable == 0
    spoon = by_task[("spoon", "handover")], by_task[("spoon", "tool_use")]
    assert [(r.trials, r.suitable) for r in spoon] == [(1, 1), (1, 0)]
    assert any("1 trials repeat" in n for n in notes)
    only = {r.key: r for r in group_rows(trials, ["object"])[0]}
    assert (only[("cup",)].trials, only[("cup",)].errors, only[("spoon",)].trials) == (3, 1, 1)


# --- The console script ------------------------------------------------------------------------


def test_cli_writes_markdown_csv_and_chart(tmp_path, capsys):
    runs = tmp_path / "runs"
    _write(runs, [_result("cup", seed=s, stable=s < 8, judgements={"handover": s < 4})
                  for s in range(10)])  # fmt: skip
    md, table, png = tmp_path / "t.md", tmp_path / "t.csv", tmp_path / "t.png"
    code = main([str(runs), "--md", str(md), "--csv", str(table), "--chart", str(png)])
    assert code == EXIT_OK
    text = md.read_text()
    # Cup, baseline: 8 of 10 stable, 4 of the 8 stable handover-ok; the paper's 80.0 beside.
    assert (
        "| cup | 80.0 [49.0, 94.3] 8/10 (paper 80.0) | 50.0 [21.5, 78.5] 4/8 (paper 83.3) |" in text
    )
    assert "10 of 10 trials have results (0 damaged, 0 missing)" in text
    assert "## Table I per instance" in text and "| cup | canonical_0 |" in text
    assert capsys.readouterr().out == ""  # --md: nothing on stdout
    rows = list(csv.DictReader(table.open()))
    stable = next(r for r in rows if r["table"] == "class" and r["model"] == "baseline"
                  and r["measure"] == "stable")  # fmt: skip
    assert (stable["k"], stable["n"], stable["paper_percent"]) == ("8", "10", "80.0")
    assert float(stable["ci95_low"]) == pytest.approx(49.02, abs=0.01)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_cli_exit_codes_and_damaged_file_does_not_stop_the_report(tmp_path, capsys):
    _write(tmp_path, [_result("cup", suitable=True), _result("cup", seed=1, stable=False)])
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "result.json").write_text('{"status": "ok", "timings_s": null}')
    assert main([str(tmp_path), "--by", "object,task"]) == EXIT_INCOMPLETE
    captured = capsys.readouterr()
    assert "| cup | handover | 2 | 50.0 [9.5, 90.5] 1/2 | 100.0 [20.7, 100.0] 1/1 |" in captured.out
    assert "damaged:" in captured.err and "junk" in captured.err
    assert "2 of 3 trials have results (1 damaged, 0 missing)" in captured.err
    (tmp_path / "junk" / "result.json").unlink()
    assert main([str(tmp_path), "--by", "instance"]) == EXIT_OK
    assert "| canonical_0 | 2 |" in capsys.readouterr().out
    grouped = tmp_path / "by.csv"
    assert main([str(tmp_path), "--by", "object", "--csv", str(grouped)]) == EXIT_OK
    (row,) = csv.DictReader(grouped.open())
    assert (row["object"], row["trials"], row["stable"], row["stable_percent"]) == (
        "cup",
        "2",
        "1",
        "50.0",
    )
    assert float(row["stable_ci95_low"]) == pytest.approx(9.45, abs=0.01)
    capsys.readouterr()
    assert main([str(tmp_path), "--by", "colour"]) == EXIT_USAGE
    assert "unknown key(s) ['colour']" in capsys.readouterr().err
    assert main([str(tmp_path / "nowhere")]) == EXIT_USAGE
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--paper", "maybe"])
    assert exc.value.code == EXIT_USAGE
    assert main([str(tmp_path / "junk")]) == EXIT_INCOMPLETE  # nothing to report


def test_cli_json_lists_problems(tmp_path, capsys):
    _job(tmp_path, 0, ["seed=0"], _result())
    _job(tmp_path, 1, ["seed=1"], None)
    assert main([str(tmp_path), "--json"]) == EXIT_INCOMPLETE
    out = json.loads(capsys.readouterr().out)
    assert out["summary"].startswith("1 of 2 trials")
    assert [p["kind"] for p in out["problems"]] == ["missing"]
    assert {c["measure"] for c in out["cells"]} == {"stable", "handover_ok", "tool_use_ok"}


def test_outputs_replace_regular_files_only(tmp_path):
    """--md /dev/stdout or a pipe must be written into, never renamed over."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        write_atomic(fifo, b"table")
        assert stat.S_ISFIFO(fifo.lstat().st_mode)
        assert os.read(reader, 100) == b"table"
    finally:
        os.close(reader)
    target = tmp_path / "real.md"
    target.write_text("old")
    link = tmp_path / "link.md"
    link.symlink_to(target)
    write_atomic(link, b"new")
    assert link.is_symlink() and target.read_text() == "new"
    write_atomic(tmp_path / "sub" / "t.csv", b"a,b\n")
    assert (tmp_path / "sub" / "t.csv").read_text() == "a,b\n"
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["t.csv"]  # no temporary left
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "sub" / "t.csv").stat().st_mode) == 0o666 & ~umask
    target.chmod(0o640)
    write_atomic(target, b"again")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_every_option_and_exit_code_is_documented():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "report.md").read_text()
    options = [o for a in build_parser()._actions for o in a.option_strings]
    assert "--chart" in options
    missing = [o for o in options if f"`{o}" not in doc]
    assert not missing, f"docs/report.md lacks {missing}"
    for code in (EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE):
        assert f"| {code} |" in doc


def test_errors_are_grouped_by_stage_and_message(tmp_path, capsys):
    results = [_result("cup", status="error", seed=s) for s in range(3)] + [_result("cup", seed=5)]
    _write(tmp_path, results)
    assert main([str(tmp_path)]) == EXIT_OK  # every file was read: errors are outcomes
    out = capsys.readouterr()
    assert "3 trials ended in an error (in no percentage):" in out.out
    assert "- 3 x execution: SimulationError: diverged: " in out.out
    assert "| cup | 100.0 [20.7, 100.0] 1/1 (paper 80.0), 3 errors |" in out.out
    assert "3 trials ended in an error: execution: SimulationError: diverged" in out.err


def test_a_rerun_that_got_through_replaces_the_error(tmp_path):
    crashed = _result("cup", status="error", judgements={})
    rerun = _result("cup", judgements={"handover": True})
    trials = [read_trial(p) for p in _write(tmp_path, [crashed, rerun])]
    table = table_one(trials)
    cells = table.rows[("cup",)]["baseline"]
    assert (cells.stable.k, cells.stable.n, cells.errors) == (1, 1, 0)
    assert cells.handover_ok.k == 1
    assert any("the rerun is counted" in n for n in table.notes)


def test_empty_chart_bars_say_why(tmp_path):
    results = [
        _result("cup", status="error"),
        _result("spoon", stable=False),
        _result("brush", judgements={}),
    ]
    rows = table_one([read_trial(p) for p in _write(tmp_path, results)]).rows
    assert _empty_label(rows[("cup",)]["baseline"]) == "1\nerrors"
    assert _empty_label(rows[("cup",)]["handover"]) == "no\ntrials"
    assert _empty_label(rows[("spoon",)]["baseline"]) == "none\nstable"
    assert _empty_label(rows[("brush",)]["baseline"]) == "not\njudged"


HYDRA_APP = """
import json, sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig


@hydra.main(version_base="1.3", config_path=None, config_name=None)
def app(cfg):
    if cfg.seed == 1:
        raise RuntimeError("worker killed")
    out = Path(HydraConfig.get().runtime.output_dir)
    (out / "result.json").write_text(Path(cfg.template).read_text())


app()
"""


def test_a_real_hydra_sweep_names_its_crashed_and_unstarted_jobs(tmp_path):
    """Against the files Hydra itself writes (multirun.yaml, .hydra/overrides.yaml)."""
    (tmp_path / "app.py").write_text(HYDRA_APP)
    (tmp_path / "template.json").write_text(json.dumps(_result()))
    sweep = tmp_path / "sweep"
    args = ["-m", "+seed=0,1,2", f"+template={tmp_path / 'template.json'}",
            f"hydra.sweep.dir={sweep}"]  # fmt: skip
    subprocess.run([sys.executable, str(tmp_path / "app.py"), *args], cwd=tmp_path,
                   capture_output=True, timeout=120, check=False)  # fmt: skip
    assert (sweep / "multirun.yaml").is_file() and (sweep / "0" / "result.json").is_file()
    shutil.rmtree(sweep / "2")  # as if the sweep had been killed before job 2 started
    result = scan([sweep])
    assert result.summary() == "1 of 3 trials have results (0 damaged, 2 missing)"
    reasons = sorted(p.reason for p in result.missing)
    assert reasons[0].startswith("job 2 of the sweep has no folder (never started)")
    assert reasons[0].endswith("overrides: +seed=2")
    assert reasons[1].startswith("job folder has no result.json")
    assert reasons[1].endswith("overrides: +seed=1")


# --- Seen and unseen objects, no contact at the end ------------------------------------------


def _seen(r: dict[str, Any], obj: str, instance: str) -> dict[str, Any]:
    r["task_model"] = {"exemplar": {"object": obj, "instance": instance, "seed": 0}}
    return r


def test_exemplar_objects_and_unseen_ones_are_rows_apart(tmp_path):
    results = [
        # spoon canonical_0 is the handover model's exemplar: its trials are "seen", the
        # baseline's on it too; canonical_1 is unseen.
        _seen(_result("spoon", constraints="task_model", instance="canonical_0", seed=0,
                      judgements={"handover": True}), "spoon", "canonical_0"),
        _seen(_result("spoon", constraints="task_model", instance="canonical_1", seed=0,
                      stable=False), "spoon", "canonical_0"),
        _result("spoon", instance="canonical_0", seed=1, judgements={"handover": False}),
        _result("spoon", instance="canonical_1", seed=1, judgements={"handover": True}),
    ]  # fmt: skip
    _write(tmp_path / "t", results)
    trials = scan([tmp_path / "t"]).trials
    assert sorted(t.on_exemplar_object for t in trials) == [False, False, True, True]
    table = table_one(trials)
    assert table.key_names == ("class", "objects")
    seen, unseen = table.rows[("spoon", "exemplar's object")], table.rows[("spoon", "unseen")]
    assert (seen["handover"].stable.k, seen["handover"].stable.n) == (1, 1)
    assert (unseen["handover"].stable.k, unseen["handover"].stable.n) == (0, 1)
    assert (seen["baseline"].handover_ok.k, unseen["baseline"].handover_ok.k) == (0, 1)
    # The paper's objects were not its exemplars: its values stand beside unseen rows only.
    assert seen["handover"].paper is None and unseen["handover"].paper is not None
    rows, _ = group_rows(trials, ["objects"])
    assert [(r.key, r.trials) for r in rows] == [(("exemplar's object",), 2), (("unseen",), 2)]
    # Only unseen objects: one row per class, as before.
    only = table_one([t for t in trials if not t.on_exemplar_object])
    assert list(only.rows) == [("spoon",)]


def test_a_stable_grasp_with_no_engine_contact_is_counted_apart(tmp_path):
    none = _result("cup", seed=0, judgements={"handover": False, "pour": False})
    none["contacts_from"] = "none"
    engine = _result("cup", seed=1, judgements={"handover": True, "pour": False})
    engine["contacts_from"] = "engine"
    _write(tmp_path / "t", [none, engine])
    trials = scan([tmp_path / "t"]).trials
    cells = table_one(trials).rows[("cup",)]["baseline"]
    assert cells.no_contact == 1
    assert (cells.handover_ok.k, cells.handover_ok.n) == (1, 2)
    assert "1 no contact at the end" in main_markdown(tmp_path / "t")
    rows, _ = group_rows(trials, ["object"])
    assert rows[0].no_contact == 1
    bad = _result("cup", seed=2)
    bad["contacts_from"] = "planned"
    _write(tmp_path / "b", [bad])
    with pytest.raises(DamagedResultError, match="contacts_from: expected 'engine', 'none'"):
        read_trial(next((tmp_path / "b").rglob("result.json")))


def main_markdown(path: Path) -> str:
    out = path / "report.md"
    main([str(path), "--md", str(out)])
    return out.read_text()


def test_library_instances_stand_in_for_the_papers_objects_and_meshes_do_not(tmp_path):
    _write(
        tmp_path,
        [
            _result("spoon", instance="random_500"),
            _result("spoon", instance="canonical_2", seed=1),
            _result("spoon", instance="corpus_ladle", seed=2),
        ],
    )
    by_instance = {t.instance: t.off_protocol for t in scan([tmp_path]).trials}
    assert by_instance["random_500"] == () and by_instance["canonical_2"] == ()
    assert "corpus_ladle is not an object of the library" in by_instance["corpus_ladle"][0]
