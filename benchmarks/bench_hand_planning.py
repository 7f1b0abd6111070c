"""Planning time per hand: from a fused cloud to the refined best grasp (issue 10, item 6).

Run: ``.venv/bin/python benchmarks/bench_hand_planning.py [--n 20] [--sim mujoco]``.

``--n`` scenes of the object library (the six classes in turn, instance seeds 0, 1, ...) are
observed as in a trial (four views, the default fusion) once; then each hand plans on the same
clouds with the baseline's criteria (P1, P2, weights 0.5/0.5) and the table filter: the
paper's 45 seeds x 3 tilts, closing, filtering, scoring and 3 refinement iterations. Printed:
the median and 90th percentile of the planning time per hand, its ratio to the Panda's
(measured in the same run, on the same clouds), candidates closed, and rejections by reason.
Targets on the 2-core CPU: <= 0.3 s for the Panda, <= 1 s for the multi-finger hand.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import Counter

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from taskgrasp_core.scoring import Scorer, ScoringContext  # noqa: E402
from taskgrasp_plugins.constraints.criteria import (  # noqa: E402
    ContactAngle,
    SurfaceQuality,
    TableClearance,
)
from taskgrasp_plugins.constraints.observe import Observer  # noqa: E402
from taskgrasp_plugins.grippers.eigengrasp import EigengraspHand  # noqa: E402
from taskgrasp_plugins.grippers.panda import PandaGripper  # noqa: E402
from taskgrasp_plugins.grippers.sampling import SeedSampler  # noqa: E402

CLASSES = ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")


def plan(hand, cloud, support_z_m: float, seed: int):
    ctx = ScoringContext(cloud, hand.spec, support_z_m, "handover", "object")
    scorer = Scorer(
        {"contact_angle": ContactAngle(), "surface_quality": SurfaceQuality()},
        {"contact_angle": 0.5, "surface_quality": 0.5},
        ctx,
    )
    table = TableClearance()
    t0 = time.perf_counter()
    gen = SeedSampler().generate(
        cloud,
        hand,
        support_z_m,
        None,
        scorer,
        lambda g: table(g, ctx),
        np.random.default_rng(seed),
    )
    return time.perf_counter() - t0, gen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--sim", default="mujoco")
    args = ap.parse_args()
    observer = Observer(sim=args.sim)
    scenes = []
    try:
        i = 0
        while len(scenes) < args.n:
            cls = CLASSES[i % len(CLASSES)]
            overrides = [f"object={cls}", f"object.seed={i // len(CLASSES)}", f"seed={i}"]
            i += 1
            try:
                obs = observer.observe(overrides)
            except Exception as exc:  # a generator that rejects this instance: skip it
                print(f"skipped {overrides}: {exc}", file=sys.stderr)
                continue
            scenes.append((cls, obs.cloud, observer_support(obs)))
    finally:
        observer.close()
    hands = {"panda": PandaGripper(), "barrett": EigengraspHand(description="barrett")}
    times: dict[str, list[float]] = {h: [] for h in hands}
    closed: dict[str, list[int]] = {h: [] for h in hands}
    rejected: dict[str, Counter[str]] = {h: Counter() for h in hands}
    found: dict[str, int] = {h: 0 for h in hands}
    for k, (_cls, cloud, support) in enumerate(scenes):
        for name, hand in hands.items():
            dt, gen = plan(hand, cloud, support, k)
            times[name].append(dt)
            closed[name].append(gen.n_closed)
            rejected[name].update(gen.rejected)
            found[name] += gen.best is not None
    peer = statistics.median(times["panda"])
    print(f"{len(scenes)} scenes ({', '.join(sorted({s[0] for s in scenes}))}), one machine")
    print("hand      median s   p90 s   x panda   closed/scene  grasp found  rejected")
    for name in hands:
        t = sorted(times[name])
        p90 = t[min(len(t) - 1, int(0.9 * len(t)))]
        med = statistics.median(t)
        print(
            f"{name:8s}  {med:8.3f}  {p90:6.3f}  {med / peer:7.2f}  "
            f"{statistics.mean(closed[name]):12.1f}  {found[name]:5d}/{len(scenes)}  "
            f"{dict(rejected[name].most_common())}"
        )


def observer_support(obs) -> float:
    """Height of the plane the object rests on: the lowest point of its mesh at rest."""
    v = obs.object.vertices_obj @ obs.T_world_obj[:3, :3].T + obs.T_world_obj[:3, 3]
    return float(v[:, 2].min())


if __name__ == "__main__":
    main()
