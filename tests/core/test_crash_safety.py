"""Crash-safe outputs, resume decisions, job states and the sweep summary (issue 11, items
1-3 and 6), with faults injected: a full disk, NaN values, cut and foreign result files."""

from __future__ import annotations

import errno
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

from taskgrasp_core import files, sweep
from taskgrasp_core.outputs import failure_result, result_json, taskgrasp_trial_finished
from taskgrasp_core.pipeline import notify_observers
from taskgrasp_core.plugins import discover
from taskgrasp_core.records import TrialRecord
from taskgrasp_core.report import read_trial
from taskgrasp_core.types import ScoredGrasp
from taskgrasp_plugins.grippers.panda_spec import panda_grasp


def _disk_full(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"bare {name}")

    return json.loads(text, parse_constant=refuse)


def _record(compose, status: str = "no_grasp") -> TrialRecord:
    from taskgrasp_core.config import unpack

    record = TrialRecord(unpack(compose("output.scene_png=false", "output.cloud_ply=false")))
    record.status = status
    return record


# --- item 1: temp file + rename, strict JSON -------------------------------------------------


def test_a_full_disk_leaves_the_old_file_whole_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "result.json"
    files.write_atomic(target, '{"old": true}')
    monkeypatch.setattr(files.os, "fsync", _disk_full)
    with pytest.raises(OSError) as exc:
        files.write_atomic(target, '{"new": ' + "1" * 100_000 + "}")
    assert exc.value.errno == errno.ENOSPC
    assert target.read_text() == '{"old": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_the_result_observer_on_a_full_disk_fails_and_writes_nothing(
    compose, tmp_path, monkeypatch
):
    monkeypatch.setattr(files.os, "fsync", _disk_full)
    pm, _ = discover()
    failed = notify_observers(pm, _record(compose), tmp_path)
    assert "No space left on device" in failed["observers_outputs"]
    assert list(tmp_path.iterdir()) == []  # no cut result.json, no temporary file


def test_nan_and_infinity_are_written_as_null_and_named(compose, tmp_path):
    record = _record(compose)
    g = panda_grasp(np.eye(4), 0.02, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    record.best = ScoredGrasp(g, {"contact_angle": float("nan"), "task": 0.5}, float("inf"))
    record.criterion_symbols = {"contact_angle": "P1", "task": "P3"}
    record.timings_s["fusion"] = float("nan")
    taskgrasp_trial_finished(record=record, run_dir=tmp_path)
    result = _strict((tmp_path / "result.json").read_text())  # no bare NaN / Infinity
    assert result["score"]["P1"] is None and result["score"]["total"] is None
    assert result["score"]["P3"] == 0.5
    assert set(result["nonfinite_values"]) == {
        "score.P1: nan",
        "score.total: inf",
        "score.by_criterion.contact_angle: nan",
        "timings_s.fusion: nan",
    }


def test_clean_for_json_converts_numpy_and_leaves_finite_values():
    cleaned, notes = files.clean_for_json(
        {"a": np.float32(1.5), "b": np.array([1.0, np.nan]), 3: (np.int64(2), "x", None)}
    )
    assert cleaned == {"a": 1.5, "b": [1.0, None], "3": [2, "x", None]}
    assert notes == ["b[1]: nan"]


# --- item 2: what resume keeps ----------------------------------------------------------------


def _written(compose, run_dir: Path, status: str = "no_grasp") -> dict:
    record = _record(compose, status)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "result.json").write_text(result_json(record))
    return dict(record.settings.config)


def test_resume_keeps_a_valid_result_for_the_same_config(compose, tmp_path):
    config = _written(compose, tmp_path)
    kept, why = sweep.resumable_result(tmp_path, {**config, "resume": True})
    assert kept is not None and why == "" and kept["status"] == "no_grasp"


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda t: t[: len(t) // 2], "damaged"),
        (lambda t: t.replace('"cloud_points": 0', '"cloud_points": NaN'), "damaged"),
        (lambda t: t.replace('"schema_version": 5', '"schema_version": 4'), "schema 4"),
        (
            lambda t: json.dumps(
                {**json.loads(t), "config": {**json.loads(t)["config"], "seed": 7}}
            ),
            "another",
        ),
    ],
    ids=["truncated", "bare-nan", "old-schema", "other-config"],
)
def test_resume_reruns_a_cut_invalid_old_or_foreign_result(compose, tmp_path, damage, reason):
    config = _written(compose, tmp_path)
    path = tmp_path / "result.json"
    text = damage(path.read_text())
    assert text != path.read_text(), "the damage must change the file"
    path.write_text(text)
    kept, why = sweep.resumable_result(tmp_path, config)
    assert kept is None and reason in why


def test_resume_reruns_a_dead_worker_but_keeps_a_trial_error(compose, tmp_path):
    config = _written(compose, tmp_path)
    sweep.record_failure(tmp_path, config, "worker", "the worker died (SIGKILL(-9))")
    kept, why = sweep.resumable_result(tmp_path, config)
    assert kept is None and "worker" in why
    result = failure_result(config, "execution", "SimulationError: diverged")
    (tmp_path / "result.json").write_text(json.dumps(result))
    kept, _ = sweep.resumable_result(tmp_path, config)
    assert kept is not None and kept["error_stage"] == "execution"


def test_resume_without_a_result_runs(tmp_path):
    assert sweep.resumable_result(tmp_path, {}) == (None, "no result.json")


# --- item 3: failures recorded without a trial record ----------------------------------------


def test_a_dead_worker_is_recorded_in_its_state_and_a_readable_result(compose, tmp_path):
    config = _written(compose, tmp_path / "job")
    (tmp_path / "job" / "result.json").unlink()
    (tmp_path / "job" / ".hydra").mkdir()
    import yaml

    (tmp_path / "job" / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    sweep.write_job_state(tmp_path, 3, "running", run_dir=str(tmp_path / "job"), started=1.0)
    state = sweep.record_dead_worker(tmp_path, 3, ["seed=3"], "worker died (SIGKILL(-9))")
    assert state["state"] == "failed" and state["error_stage"] == "worker"
    trial = read_trial(tmp_path / "job" / "result.json")  # the report reads it, as an error
    assert trial.status == "error" and trial.error.startswith("worker: worker died")
    assert trial.object_class == "screwdriver" and trial.sim == "mujoco"


# --- item 6: counting, progress and summary ---------------------------------------------------


def _states(tmp_path: Path) -> None:
    sweep.write_job_state(tmp_path, 0, "done", status="ok", started=0.0)
    sweep.write_job_state(tmp_path, 1, "done", status="error", error_stage="scene", error="x")
    sweep.write_job_state(tmp_path, 2, "skipped", status="no_grasp")
    sweep.write_job_state(tmp_path, 3, "failed", status="error", error_stage="worker", error="k")
    sweep.write_job_state(tmp_path, 4, "running")


def test_counts_say_what_every_job_came_to(tmp_path):
    _states(tmp_path)
    c = sweep.count(sweep.read_job_states(tmp_path), total=6)
    assert (c.done, c.failed, c.skipped, c.running) == (2, 2, 1, 1)
    assert c.statuses == {"ok": 1, "error": 1, "no_grasp": 1}
    assert c.finished == 4 and c.missing == 2
    assert sweep.sweep_exit_code(c) == 1
    clean = sweep.count({0: {"state": "done", "status": "ok"}}, total=1)
    assert sweep.sweep_exit_code(clean) == 0


def test_states_of_an_earlier_run_are_not_counted(tmp_path):
    _states(tmp_path)
    later = sweep.read_job_states(tmp_path, since=2e9)  # a run that starts after them
    assert later == {}


def test_progress_bar_and_summary(tmp_path):
    _states(tmp_path)
    out = io.StringIO()
    progress = sweep.SweepProgress(tmp_path, total=6, stream=out, poll_s=0.05, force=True)
    progress.started = 0.0  # count the states above, as if written during the sweep
    progress.start()
    c = progress.stop()
    text = out.getvalue()
    assert "done 2, failed 2, skipped 1, running 1" in text
    assert "trials/min" in text and "left" in text
    summary = [line for line in text.splitlines() if line.startswith("taskgrasp sweep:")]
    assert len(summary) == 1
    assert "6 jobs: 2 done (1 error, 1 no_grasp, 1 ok), 2 failed, 1 skipped" in summary[0]
    assert "2 missing" in summary[0]
    assert "job 3 (): worker: k" in text and "job 1 (): scene: x" in text
    assert c.failed == 2


def test_expand_jobs_matches_hydra_basic_sweeper():
    hydra = {
        "sweeper": {
            "_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
            "params": {"seed": "range(0,3)"},
        },
        "overrides": {"task": ["object=cup,spoon", "+experiment=tiny"]},
    }
    jobs = sweep.expand_jobs(hydra)
    assert jobs is not None and len(jobs) == 6
    assert ("seed=0", "object=cup", "+experiment=tiny") in jobs
    assert sweep.expand_jobs({"sweeper": {"_target_": "my.Sweeper"}}) is None


# --- CLI: --experimental-rerun is off -----------------------------------------------------------


def test_experimental_rerun_is_refused_naming_the_pickle(capsys):
    from taskgrasp_core.cli import EXIT_CONFIG_ERROR, main

    with pytest.raises(SystemExit) as exc:
        main(["--experimental-rerun", "outputs/x/.hydra/config.pickle"])
    assert exc.value.code == EXIT_CONFIG_ERROR
    assert "unpickles" in capsys.readouterr().err
