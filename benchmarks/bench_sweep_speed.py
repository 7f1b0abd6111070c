"""Sweep speed: trials per minute of the default trial with 1 and 2 workers, and the baseline
sweep's wall time with one trial judged for both tasks (``task.also_judge``) against one trial
per task, on a reduced trial count; extrapolated to the 530 trials of Table I + the hammer set.

Run: ``.venv/bin/python benchmarks/bench_sweep_speed.py [trials]`` (default 4 trials per
measurement; MUJOCO_GL=egl, one thread per worker). Each measurement is one
``taskgrasp -m ... hydra/launcher=joblib`` command in a fresh folder under ``$TMPDIR``:

- ``default x1`` / ``default x2``: the bare default trial (screwdriver, handover, task model,
  scene.png and cloud.ply written), seeds 0..N-1, ``hydra.launcher.n_jobs`` 1 and 2;
- ``baseline judged twice``: ``+experiment=table1_baseline`` reduced to N trials (screwdriver
  and spoon, canonical_0, seeds 0..N/2-1), each grasp judged for handover and tool use;
- ``baseline per task``: the same N grasps run once per task (``task=handover,tool_use``,
  ``task.also_judge=[]``): 2N trials, the sweep before item 4.

Rates come from the job state files (first job's start to last job's end: the pool's steady
state, without the ~10 s of process start); the command's wall time is printed beside them,
and the CPU seconds per trial (the command and its workers), which do not depend on how busy
a shared machine is: 530 trials x CPU per trial / 2 cores is the idle-machine estimate.
Target (issue 11): the 530 trials in <= 30 min on the 2-core machine with MuJoCo.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TABLE_I_AND_HAMMER_TRIALS = 530
TARGET_MIN = 30.0
BIN = Path(sys.executable).parent


def sweep(name: str, args: list[str], n_jobs: int, root: Path) -> dict[str, float]:
    """Run one sweep; its wall time, jobs, and the steady-state minutes per job."""
    out = root / name.replace(" ", "_")
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [
        str(BIN / "taskgrasp"),
        "-m",
        *args,
        "hydra/launcher=joblib",
        f"hydra.launcher.n_jobs={n_jobs}",
        f"hydra.sweep.dir={out}",
    ]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the command and its reaped workers: what the trials cost on an idle machine.
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    states = [json.loads(p.read_text()) for p in (out / ".taskgrasp" / "jobs").glob("*.json")]
    ok = sum(1 for s in states if s.get("status") in ("ok", "no_grasp"))
    first = min(float(s["started"]) for s in states)
    last = max(float(s["updated"]) for s in states)
    span = last - first
    print(
        f"{name:24s} jobs {len(states):2d} ({ok} ok/no_grasp, exit {proc.returncode})  "
        f"wall {wall:6.1f} s  jobs span {span:6.1f} s  {len(states) / span * 60:5.2f} trials/min"
        f"  CPU {cpu / len(states):5.1f} s/trial"
    )
    return {"jobs": len(states), "wall_s": wall, "span_s": span, "cpu_s": cpu}


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 4
    half = max(1, n // 2)
    seeds = ",".join(str(i) for i in range(n))
    base = [
        "+experiment=table1_baseline",
        "object=screwdriver,spoon",
        "object.instance=canonical_0",
        f"seed={','.join(str(i) for i in range(half))}",
    ]
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    print(f"{n} trials per measurement, outputs under {root}; the machine may be shared\n")
    r1 = sweep("default x1", [f"seed={seeds}"], 1, root)
    r2 = sweep("default x2", [f"seed={seeds}"], 2, root)
    judged = sweep("baseline judged twice", base, 2, root)
    per_task = sweep(
        "baseline per task", [*base, "task=handover,tool_use", "task.also_judge=[]"], 2, root
    )
    rate1 = r1["jobs"] / r1["span_s"] * 60
    rate2 = r2["jobs"] / r2["span_s"] * 60
    print(f"\n2 workers / 1 worker: {rate2 / rate1:.2f}x the trials per minute")
    print(
        f"baseline: {judged['span_s']:.0f} s for {judged['jobs']} grasps judged twice vs "
        f"{per_task['span_s']:.0f} s for the same grasps run per task "
        f"({per_task['span_s'] / judged['span_s']:.2f}x)"
    )
    # The per-task sweep runs the same grasps as the judged-twice one, twice over: the CPU
    # they differ by is what a trial costs beyond the process starts both pay.
    marginal = (per_task["cpu_s"] - judged["cpu_s"]) / (per_task["jobs"] - judged["jobs"])
    fixed = judged["cpu_s"] - judged["jobs"] * marginal
    idle_marginal = (fixed + TABLE_I_AND_HAMMER_TRIALS * marginal) / 2 / 60
    print(
        f"CPU per trial beyond process start (Table I baseline settings): {marginal:.1f} s; "
        f"start {fixed:.0f} s: {TABLE_I_AND_HAMMER_TRIALS} trials on an idle 2-core machine "
        f"~{idle_marginal:.0f} min; target <= {TARGET_MIN:.0f} min: "
        f"{'met' if idle_marginal <= TARGET_MIN else 'NOT met'}"
    )
    rate_t1 = judged["jobs"] / judged["span_s"] * 60
    cpu_t1 = judged["cpu_s"] / judged["jobs"]
    idle = TABLE_I_AND_HAMMER_TRIALS * cpu_t1 / 2 / 60
    print(
        f"on an idle 2-core machine (CPU time per trial of Table I's settings, {cpu_t1:.1f} s, "
        f"over 2 cores, process start included): {idle:.0f} min for "
        f"{TABLE_I_AND_HAMMER_TRIALS} trials; target <= {TARGET_MIN:.0f} min: "
        f"{'met' if idle <= TARGET_MIN else 'NOT met'}"
    )
    for what, rate in (("the default trial", rate2), ("Table I's settings", rate_t1)):
        minutes = TABLE_I_AND_HAMMER_TRIALS / rate
        verdict = "met" if minutes <= TARGET_MIN else "NOT met"
        print(
            f"{TABLE_I_AND_HAMMER_TRIALS} trials at {rate:.2f} trials/min ({what}, 2 workers): "
            f"{minutes:.0f} min; target <= {TARGET_MIN:.0f} min: {verdict}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
