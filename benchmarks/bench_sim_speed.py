"""Wall time of one trial in PyBullet against MuJoCo, stage by stage, in the same process.

Run: ``.venv/bin/python benchmarks/bench_sim_speed.py [repeats]`` (default 3 repeats; the
median of each stage is reported). A trial is the contract box scene build and settle
(``reset``), a 4-view render of the default 640 x 360 rig, and the execution of one fixed
top-down grasp with the paper's protocol (lift 10 cm, hold 10 s). Target: PyBullet within 2x
of MuJoCo overall.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_sim_agreement import GRASPS, LAYOUT, box_scene  # noqa: E402

from taskgrasp_core.cameras import CameraRig  # noqa: E402
from taskgrasp_core.types import ExecutionProtocol  # noqa: E402
from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec  # noqa: E402
from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend  # noqa: E402
from taskgrasp_plugins.simulators.pybullet_panda import PybulletPandaBackend  # noqa: E402

STAGES = ("reset", "render", "execute")


def trial(backend: Any) -> dict[str, float]:
    """Seconds per stage of one trial (the grasp is the agreement set's centred one)."""
    g = GRASPS[0]
    out: dict[str, float] = {}
    t = time.perf_counter()
    T = backend.reset(box_scene(0.0), seed=0).T_world_obj
    out["reset"] = time.perf_counter() - t
    t = time.perf_counter()
    backend.render(CameraRig().cameras(LAYOUT))
    out["render"] = time.perf_counter() - t
    t = time.perf_counter()
    res = backend.execute(g.grasp(T), panda_gripper_spec(), ExecutionProtocol())
    out["execute"] = time.perf_counter() - t
    if not res.stable:
        print(f"  note: {backend.name} did not hold the benchmark grasp: {res.reason}")
    return out


def main(argv: list[str]) -> int:
    repeats = int(argv[0]) if argv else 3
    engines = {"pybullet": PybulletPandaBackend(), "mujoco": MujocoPandaBackend()}
    times: dict[str, dict[str, list[float]]] = {k: {s: [] for s in STAGES} for k in engines}
    for _ in range(repeats):
        for name, b in engines.items():  # interleaved so machine load hits both alike
            for s, v in trial(b).items():
                times[name][s].append(v)
    for b in engines.values():
        b.close()
    med = {k: {s: statistics.median(v) for s, v in st.items()} for k, st in times.items()}
    print(f"median of {repeats} trials, seconds")
    print(f"{'stage':10s} {'pybullet':>9s} {'mujoco':>9s} {'ratio':>7s}")
    for s in (*STAGES, "total"):
        a = sum(med["pybullet"].values()) if s == "total" else med["pybullet"][s]
        m = sum(med["mujoco"].values()) if s == "total" else med["mujoco"][s]
        print(f"{s:10s} {a:9.3f} {m:9.3f} {a / m:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
