"""Sweeps with faults (issue 11, items 1-3, 6, 7): a lost result, a killed worker, a killed
sweep resumed, config errors, and the Ray and submitit launchers on this machine.

The sweeps use ``+experiment=tiny`` (a trial of a few seconds); those marked slow take minutes
on a shared 2-core machine and run with ``bash tools/test.sh --slow``.
"""

from __future__ import annotations

import errno
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from taskgrasp_core import files
from taskgrasp_core.cli import EXIT_CONFIG_ERROR, EXIT_TRIAL_ERROR, run_config
from taskgrasp_core.report import scan

VENV_BIN = Path(sys.executable).parent
ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _taskgrasp(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [str(VENV_BIN / "taskgrasp"), *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        **kw,
    )


def _run(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    p = _taskgrasp(*args, cwd=cwd)
    out, err = p.communicate(timeout=timeout)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def _states(sweep_dir: Path) -> dict[int, dict]:
    out = {}
    for p in (sweep_dir / ".taskgrasp" / "jobs").glob("*.json"):
        try:
            d = json.loads(p.read_text())
        except ValueError:
            continue  # being replaced
        out[d["num"]] = d
    return out


def _results(sweep_dir: Path) -> dict[str, dict]:
    """Every job's result.json by job folder, less what varies between runs (times)."""
    out = {}
    for p in sorted(sweep_dir.glob("*/result.json")):
        r = json.loads(p.read_text())
        r.pop("timings_s")
        if r.get("execution"):
            r["execution"].pop("phase_times_s", None)
        r["config"].pop("resume", None)
        out[p.parent.name] = r
    return out


def _summary(stderr: str) -> str:
    lines = [s for s in stderr.splitlines() if s.startswith("taskgrasp sweep:")]
    assert len(lines) == 1, stderr[-3000:]
    return lines[0]


TINY = ("+experiment=tiny",)


# --- item 1: a result that cannot be written --------------------------------------------------


def test_a_trial_whose_result_cannot_be_written_exits_1_and_says_so(
    compose, tmp_path, monkeypatch, capsys
):
    def disk_full(*_a, **_k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    cfg = compose(*TINY)
    monkeypatch.setattr(files.os, "fsync", disk_full)
    code = run_config(cfg, tmp_path)
    err = capsys.readouterr().err
    assert code == EXIT_TRIAL_ERROR
    assert "observer observers_outputs failed: OSError: [Errno 28]" in err
    assert "result could not be written" in err
    assert not (tmp_path / "result.json").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


# --- item 3: a diverging simulation, exit codes --------------------------------------------------


def test_a_diverging_simulation_is_a_recorded_failure_of_its_stage(compose, tmp_path):
    import functools

    from taskgrasp_core.config import unpack
    from taskgrasp_core.errors import SimulationError
    from taskgrasp_core.pipeline import run_trial
    from taskgrasp_core.plugins import build_registry, discover

    pm, infos = discover()
    registry = build_registry(pm, infos)
    real = registry.factories["simulators"]["mujoco"]

    @functools.wraps(real)
    def diverging(**settings):
        sim = real(**settings)

        def execute(*_a, **_k):
            raise SimulationError("MuJoCo diverged: non-finite qacc at t=0.42 s")

        sim.execute = execute
        return sim

    registry.factories["simulators"]["mujoco"] = diverging
    record = run_trial(unpack(compose(*TINY)), registry, pm, tmp_path)
    assert record.status == "error" and record.error_stage == "execution"
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["error_stage"] == "execution" and "diverged" in result["error"]
    assert result["execution"] is None and result["grasp"] is not None


def test_hydra_config_errors_exit_2(tmp_path):
    out = _run("task=nope", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert out.returncode == EXIT_CONFIG_ERROR, out.stderr
    assert "nope" in out.stderr


def test_a_sweep_with_a_failed_job_exits_1_and_lists_it(tmp_path):
    # Job 1 cannot reach the object: recorded as failed in stage scene, job 0 still runs.
    out = _run("-m", *TINY, "sim.max_reach_m=0.9,0.1", f"hydra.sweep.dir={tmp_path}", cwd=tmp_path)
    assert out.returncode == EXIT_TRIAL_ERROR, out.stderr
    summary = _summary(out.stderr)
    assert "2 jobs: 2 done" in summary and "1 failed" in summary and "0 missing" in summary
    [listed] = [s for s in out.stderr.splitlines() if s.startswith("  job 1 (")]
    assert "sim.max_reach_m=0.1" in listed and "): scene: UnreachableError" in listed
    status = {n: s["status"] for n, s in _states(tmp_path).items()}
    assert status[1] == "error" and status[0] in ("ok", "no_grasp")


# --- item 3: a killed worker, a killed sweep --------------------------------------------------


@pytest.mark.slow
def test_a_killed_joblib_worker_fails_its_job_and_the_sweep_goes_on(tmp_path):
    """Job 1's worker is killed each time it runs job 1 (an out-of-memory kill stands in):
    it is recorded as failed in stage worker, every other job has its result."""
    sweep = tmp_path / "sweep"
    p = _taskgrasp(
        "-m", *TINY, "seed=0,1,2,3", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep}", cwd=tmp_path,
    )  # fmt: skip
    killed: set[int] = set()
    while p.poll() is None:
        s = _states(sweep).get(1)
        if s and s["state"] == "running" and s["pid"] not in killed:
            time.sleep(0.5)
            os.kill(s["pid"], signal.SIGKILL)
            killed.add(s["pid"])
        time.sleep(0.2)
    _, err = p.communicate()
    assert len(killed) == 2, "job 1 runs once in the pool and once alone"
    assert p.returncode == EXIT_TRIAL_ERROR, err[-3000:]
    states = _states(sweep)
    assert states[1]["state"] == "failed" and states[1]["error_stage"] == "worker"
    assert "SIGKILL" in states[1]["error"]
    assert all(states[i]["state"] == "done" for i in (0, 2, 3))
    summary = _summary(err)
    assert "4 jobs: 3 done" in summary and "1 failed" in summary
    report = scan([sweep])  # the report counts job 1 as an error trial, not as missing
    assert not report.problems
    assert {t.error.split(":")[0] for t in report.trials if t.status == "error"} == {"worker"}


@pytest.mark.slow
def test_a_sweep_killed_midway_and_resumed_equals_an_uninterrupted_one(tmp_path):
    args = ("-m", *TINY, "seed=0,1,2,3", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    whole = _run(*args, f"hydra.sweep.dir={tmp_path / 'whole'}", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr[-3000:]

    cut = tmp_path / "cut"
    p = _taskgrasp(*args, f"hydra.sweep.dir={cut}", cwd=tmp_path, start_new_session=True)
    while p.poll() is None:
        states = _states(cut).values()
        if any(s["state"] == "done" for s in states) and any(
            s["state"] == "running" for s in states
        ):
            os.killpg(p.pid, signal.SIGKILL)  # the launcher and its workers, no clean-up
            break
        time.sleep(0.2)
    p.communicate()
    finished = set(_results(cut))
    assert 1 <= len(finished) < 4, "killed midway"

    resumed = _run(*args, f"hydra.sweep.dir={cut}", "resume=true", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    summary = _summary(resumed.stderr)
    assert f"{len(finished)} skipped (resume)" in summary and "0 missing" in summary
    assert _results(cut) == _results(tmp_path / "whole")


# --- item 7: Ray and submitit -----------------------------------------------------------------


def _need(module: str, extra: str) -> None:
    """Skip when the launcher's package is missing, or fail under ``tools/test.sh --slow``
    (TASKGRASP_REQUIRE_EXTRAS=1), which installs it: there a skip would hide a broken
    install."""
    if importlib.util.find_spec(module) is None:
        why = f"{module} is not installed: pip install 'taskgrasp[{extra}]'"
        if os.environ.get("TASKGRASP_REQUIRE_EXTRAS") == "1":
            pytest.fail(why)
        pytest.skip(why)


@pytest.mark.slow
def test_ray_launcher_runs_a_small_sweep_on_a_local_ray(tmp_path):
    _need("ray", "ray")
    _need("hydra_plugins.hydra_ray_launcher", "ray")
    out = _run(
        "-m", *TINY, "seed=0,1", "hydra/launcher=ray", "hydra.launcher.ray.init.num_cpus=2",
        f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    assert "2 jobs: 2 done" in _summary(out.stderr)
    assert len(_results(tmp_path / "sweep")) == 2
    print(out.stdout[-2000:], out.stderr[-2000:])  # the closing note quotes the Ray run


@pytest.mark.slow
def test_slurm_launcher_on_submitits_local_executor(tmp_path):
    _need("submitit", "slurm")
    _need("hydra_plugins.hydra_submitit_launcher", "slurm")
    sweep = tmp_path / "sweep"
    out = _run(
        "-m", *TINY, "seed=0,1", "sim.max_reach_m=0.9,0.1", "hydra/launcher=slurm_local",
        f"hydra.sweep.dir={sweep}", cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == EXIT_TRIAL_ERROR, out.stderr[-3000:]
    summary = _summary(out.stderr)
    assert "4 jobs: 4 done" in summary and "2 failed" in summary
    assert (sweep / ".submitit").is_dir()
    assert len(_results(sweep)) == 4
