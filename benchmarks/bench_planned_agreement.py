"""Verdict agreement between MuJoCo and PyBullet on 20 grasps planned by the full pipeline.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/bench_planned_agreement.py [--out rows.json]``
(a few minutes on 2 cores).

Each trial is composed exactly as the console script composes it (Hydra's compose API with the
default selection, ``+sim=mujoco``, no scene picture) and run with
:func:`taskgrasp_core.pipeline.run_trial`: scene, 4 views, TSDF fusion, oracle keypoints,
baseline P1 + P2 grasp generation, and execution in MuJoCo with the paper's protocol (lift
10 cm, hold 10 s). The planned best grasp is then executed unchanged in PyBullet, built from
the registry with the settings of ``conf/sim/pybullet.yaml``, on the same object at the same
initial pose and seed, with the same gripper and protocol. The trials come from a fixed list
of (object class, instance, seed); those that produce no grasp are skipped until 20 have one.

Each engine settles the object on its own, so the two rest poses differ by about a millimetre
(and a fraction of a degree); the grasp is planned on MuJoCo's rest pose and PyBullet executes
it in world coordinates as planned. The table reports that difference per grasp (``rest``)
along with each engine's verdict and reason, and the script prints the agreement fraction and
the wall time; ``--out`` writes every row, with diagnostics, as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from taskgrasp_core.config import (  # noqa: E402
    TrialSettings,
    register_schemas,
    unpack,
    with_default_selection,
)
from taskgrasp_core.geometry import transform_points  # noqa: E402
from taskgrasp_core.pipeline import run_trial  # noqa: E402
from taskgrasp_core.plugins import Registry, load_registry  # noqa: E402
from taskgrasp_core.records import TrialRecord  # noqa: E402
from taskgrasp_core.types import ExecutionResult, SceneSpec  # noqa: E402

N_GRASPS = 20

# (object class, instance, seed), interleaved across classes so that the first 20 that yield a
# grasp cover every class; the tail is spare for trials that end without a grasp.
TRIALS: tuple[tuple[str, str, int], ...] = (
    ("screwdriver", "canonical_0", 0),
    ("cup", "canonical_0", 0),
    ("brush", "canonical_0", 0),
    ("dustpan", "canonical_0", 0),
    ("hammer", "canonical_0", 0),
    ("spoon", "canonical_0", 0),
    ("screwdriver", "canonical_1", 0),
    ("cup", "canonical_1", 0),
    ("screwdriver", "canonical_2", 0),
    ("screwdriver", "canonical_0", 1),
    ("cup", "canonical_0", 1),
    ("brush", "canonical_0", 1),
    ("dustpan", "canonical_0", 1),
    ("hammer", "canonical_0", 1),
    ("spoon", "canonical_0", 1),
    ("screwdriver", "canonical_1", 1),
    ("cup", "canonical_1", 1),
    ("screwdriver", "canonical_2", 1),
    ("screwdriver", "canonical_0", 2),
    ("hammer", "canonical_0", 2),
    ("spoon", "canonical_0", 2),
    ("brush", "canonical_0", 2),
    ("dustpan", "canonical_0", 2),
    ("cup", "canonical_0", 2),
    ("screwdriver", "canonical_1", 2),
    ("screwdriver", "canonical_2", 2),
    ("screwdriver", "canonical_0", 3),
    ("cup", "canonical_1", 2),
)


@dataclass
class Row:
    """One planned grasp and both engines' outcomes, with what helps explain a disagreement."""

    object: str
    instance: str
    seed: int
    width_m: float
    score: float
    mujoco_stable: bool
    mujoco_reason: str
    mujoco_failed: bool
    mujoco_raise_m: float
    pybullet_stable: bool
    pybullet_reason: str
    pybullet_failed: bool
    pybullet_raise_m: float
    agree: bool
    rest_shift_mm: float  # PyBullet rest position minus MuJoCo's
    rest_turn_deg: float  # rotation between the two rest orientations
    com_offset_mm: float  # COM's distance from the closing axis (lever arm for pivoting)
    approach_tilt_deg: float  # approach axis from straight down
    mujoco_contacts: int  # finger-object contact points after closing
    pybullet_contacts: int
    contact_gap_mm: float  # distance between the two engines' contact centroids (obj frame)
    mujoco_phases_s: dict[str, float] = field(default_factory=dict)
    pybullet_phases_s: dict[str, float] = field(default_factory=dict)


def compose_settings(overrides: list[str]) -> TrialSettings:
    """The trial settings the console script would build from ``overrides``."""
    from hydra import compose, initialize_config_module

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=with_default_selection(overrides))
    return unpack(cfg)


def overrides_for(cls: str, instance: str, seed: int, sim: str) -> list[str]:
    return [
        f"object={cls}",
        f"object.instance={instance}",
        f"seed={seed}",
        f"+sim={sim}",
        # The setup its figures were measured with (docs/benchmarks.md), not today's defaults.
        "fusion=tsdf",
        "keypoints=oracle",
        "output.scene_png=false",
        "output.cloud_ply=false",
    ]


def _turn_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


def _centroid_gap_mm(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    return float(np.linalg.norm(a.mean(axis=0) - b.mean(axis=0)) * 1000)


def diagnostics(record: TrialRecord, T_rest_pb: np.ndarray, pb: ExecutionResult) -> dict:
    """Rest-pose difference, grasp geometry about the COM, and contacts of both engines."""
    assert record.scene is not None and record.object is not None and record.best is not None
    assert record.execution is not None
    T_rest_mj = record.scene.T_world_obj
    T_g = record.best.grasp.T_world_gripper
    com_w = transform_points(T_rest_mj, record.object.com_obj[None])[0]
    axis = T_g[:3, 1]  # closing axis
    d = com_w - T_g[:3, 3]
    lever = d - (d @ axis) * axis
    mj_c = record.execution.finger_contacts_obj
    return {
        "rest_shift_mm": float(np.linalg.norm(T_rest_pb[:3, 3] - T_rest_mj[:3, 3]) * 1000),
        "rest_turn_deg": _turn_deg(T_rest_mj[:3, :3], T_rest_pb[:3, :3]),
        "com_offset_mm": float(np.linalg.norm(lever) * 1000),
        "approach_tilt_deg": math.degrees(math.acos(float(np.clip(-T_g[2, 2], -1.0, 1.0)))),
        "mujoco_contacts": len(mj_c),
        "pybullet_contacts": len(pb.finger_contacts_obj),
        "contact_gap_mm": _centroid_gap_mm(mj_c, pb.finger_contacts_obj),
    }


def run_one(
    cls: str, instance: str, seed: int, registry: Registry, pm: Any, run_dir: Path
) -> Row | None:
    """Plan and execute in MuJoCo, execute the same grasp in PyBullet; None if no grasp."""
    settings = compose_settings(overrides_for(cls, instance, seed, "mujoco"))
    record = run_trial(settings, registry, pm, run_dir)
    if record.status != "ok" or record.best is None or record.execution is None:
        print(f"    {cls} {instance} s{seed}: {record.status} {record.error or ''}".rstrip())
        return None
    assert record.object is not None and record.T_world_obj_initial is not None
    pb_settings = compose_settings(overrides_for(cls, instance, seed, "pybullet"))
    sim = registry.create("simulators", "pybullet", pb_settings.sim.settings, "sim")
    gripper = registry.create(
        "grippers", settings.gripper.name, settings.gripper.settings, "gripper"
    )
    try:
        scene = SceneSpec(settings.layout, record.object, record.T_world_obj_initial)
        rest = sim.reset(scene, settings.seed)
        pb = sim.execute(record.best.grasp, gripper.spec, settings.protocol)
    finally:
        sim.close()
    mj = record.execution
    return Row(
        object=cls,
        instance=instance,
        seed=seed,
        width_m=float(np.sum(record.best.grasp.joint_positions[:2])),
        score=float(record.best.total),
        mujoco_stable=mj.stable,
        mujoco_reason=mj.reason,
        mujoco_failed=mj.failed,
        mujoco_raise_m=float(mj.final_height_m),
        pybullet_stable=pb.stable,
        pybullet_reason=pb.reason,
        pybullet_failed=pb.failed,
        pybullet_raise_m=float(pb.final_height_m),
        agree=mj.stable == pb.stable,
        mujoco_phases_s=dict(mj.phase_times_s),
        pybullet_phases_s=dict(pb.phase_times_s),
        **diagnostics(record, rest.T_world_obj, pb),
    )


def _verdict(stable: bool, reason: str, width: int) -> str:
    return f"{'ok ' if stable else 'NO '}{reason}"[:width]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write the rows as JSON to this file")
    ap.add_argument("-n", type=int, default=N_GRASPS, help="number of planned grasps")
    args = ap.parse_args(argv)
    registry, pm = load_registry()
    rows: list[Row] = []
    t0 = time.perf_counter()
    print(
        f"{'#':>2}  {'object':11s} {'inst':4s} {'s':>1s} {'w cm':>5s} {'score':>5s} "
        f"{'rest':>6s}  {'mujoco':34s} {'pybullet':34s}"
    )
    with tempfile.TemporaryDirectory(prefix="bench_planned_") as tmp:
        for k, (cls, inst, seed) in enumerate(TRIALS):
            if len(rows) >= args.n:
                break
            row = run_one(cls, inst, seed, registry, pm, Path(tmp) / f"{k:02d}")
            if row is None:
                continue
            rows.append(row)
            mark = " " if row.agree else "!"
            print(
                f"{len(rows) - 1:2d}{mark} {cls:11s} {inst[-1]:4s} {seed:1d} "
                f"{row.width_m * 100:5.2f} {row.score:5.3f} {row.rest_shift_mm:4.1f}mm  "
                f"{_verdict(row.mujoco_stable, row.mujoco_reason, 34):34s} "
                f"{_verdict(row.pybullet_stable, row.pybullet_reason, 34):34s}",
                flush=True,
            )
    wall = time.perf_counter() - t0
    n = len(rows)
    agree = sum(r.agree for r in rows)
    held = {e: sum(getattr(r, f"{e}_stable") for r in rows) for e in ("mujoco", "pybullet")}
    print(
        f"\nverdicts agree on {agree}/{n} = {agree / max(n, 1):.0%} of the planned grasps; "
        f"held: mujoco {held['mujoco']}/{n}, pybullet {held['pybullet']}/{n} ({wall:.0f} s)"
    )
    for i, r in enumerate(rows):
        if r.agree:
            continue
        print(
            f"  #{i} {r.object} {r.instance} seed {r.seed}: width {r.width_m * 100:.2f} cm, "
            f"COM {r.com_offset_mm:.0f} mm off the closing axis, tilt {r.approach_tilt_deg:.0f} "
            f"deg, rest poses {r.rest_shift_mm:.1f} mm / {r.rest_turn_deg:.2f} deg apart, "
            f"contacts mujoco {r.mujoco_contacts} pybullet {r.pybullet_contacts}\n"
            f"     mujoco:   {r.mujoco_reason}\n     pybullet: {r.pybullet_reason}"
        )
    if args.out:
        args.out.write_text(
            json.dumps(
                {"agree": agree, "n": n, "wall_s": wall, "rows": [asdict(r) for r in rows]},
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main(sys.argv[1:]))
