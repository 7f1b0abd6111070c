"""taskgrasp-report over hand-made result.json files."""

from __future__ import annotations

import json

from taskgrasp_core.report import main, summarise


def _result(cls: str, status: str = "ok", stable: bool | None = True, suitable=None) -> dict:
    return {
        "status": status,
        "object": {"class": cls, "instance": "canonical_0"},
        "task": "handover",
        "sim": "mujoco",
        "fusion": "tsdf",
        "gripper": "panda",
        "keypoints_detector": "oracle",
        "execution": None if stable is None else {"stable": stable, "failed": False},
        "task_suitable": suitable,
        "timings_s": {"scene": 0.5, "execution": 0.5},
    }


def _write(tmp_path, results):
    for i, r in enumerate(results):
        d = tmp_path / f"{i}"
        d.mkdir()
        (d / "result.json").write_text(json.dumps(r))


def test_counts_follow_table_one(tmp_path):
    _write(
        tmp_path,
        [
            _result("cup", suitable=True),
            _result("cup", suitable=False),
            _result("cup", stable=False),
            _result("cup", status="no_grasp", stable=None),
            _result("spoon", status="error", stable=None),
        ],
    )
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "result.json").write_text("{not json")
    rows, skipped = summarise(sorted(tmp_path.rglob("result.json")), ["object"])
    cup, spoon = rows
    assert (cup.trials, cup.stable, cup.judged, cup.suitable, cup.no_grasp) == (4, 2, 2, 1, 1)
    assert (spoon.trials, spoon.errors) == (1, 1)
    assert len(skipped) == 1 and "junk" in skipped[0]


def test_cli_prints_markdown_and_rejects_bad_keys(tmp_path, capsys):
    _write(tmp_path, [_result("cup", suitable=True), _result("cup", stable=False)])
    assert main([str(tmp_path), "--by", "object,task"]) == 0
    out = capsys.readouterr().out
    assert "| cup | handover | 2 | 50.0 | 100.0 | 0 | 0 | 0 | 1.00 |" in out
    assert main([str(tmp_path), "--by", "colour"]) == 2
    assert "unknown key(s) ['colour']" in capsys.readouterr().err
    assert main([str(tmp_path / "nowhere")]) == 2
