"""Planning time per hand: from a fused cloud to the refined best grasp (issue 10, item 6).

Run: ``.venv/bin/python benchmarks/bench_hand_planning.py [--n 20] [--sim mujoco]
[--clouds FILE] [--reference] [--variant OVERRIDE ...] [--save FILE] [--compare FILE]``.

``--n`` scenes of the object library (the six classes in turn, instance seeds 0, 1, ...) are
observed as in a trial (four views, the default fusion) once; then each hand plans on the same
clouds as a baseline trial plans (``constraints=baseline``, the hand's and the sampler's
configs from ``conf/``: the paper's 45 seeds x 3 tilts or palm rotations, up to 3 rounds,
closing, the table filter, P1 + P2, 3 refinement iterations). Each hand first plans once on
the first cloud untimed, so the one-time set-up (reading the hand's meshes) is reported
apart from the planning.

Printed per hand: the median and 90th percentile of the wall-clock planning time, the median
CPU time of the process, their ratio to the Panda's (same run, same clouds), candidates closed,
grasps found and rejections by reason; and per scene the best score. ``--reference`` also
plans with the eigengrasp hands' one-pose-at-a-time closing (``close_on``, the reference that
the batched ``close_many`` must equal) and says on how many scenes the best grasps agree.
``--variant gripper.friction_mu=null`` (repeatable) also plans with the BarrettHand's config
changed by that override, in the same run (the cost or gain of one setting, under the same
load); its run is named ``barrett[OVERRIDE]``. ``--clouds FILE`` keeps the observed clouds in
an ``.npz`` (read if it exists, written if not), ``--save FILE`` writes the per-scene results
as JSON and ``--compare FILE`` prints them next to an earlier run's (a different commit,
say). Targets on the 2-core CPU: <= 0.3 s for the Panda, <= 1 s for the multi-finger hand; on
a shared machine report the load (printed) and the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from taskgrasp_core.pipeline import build_planner  # noqa: E402
from taskgrasp_core.plugins import build_registry, discover  # noqa: E402
from taskgrasp_core.scoring import Scorer, ScoringContext  # noqa: E402
from taskgrasp_core.types import SurfaceCloud  # noqa: E402
from taskgrasp_plugins.constraints.observe import Observer, compose_settings  # noqa: E402

CLASSES = ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")
HANDS = ("panda", "barrett")

Scene = tuple[str, SurfaceCloud, float]


def observe(n: int, sim: str) -> list[Scene]:
    """``n`` library scenes observed and fused as a trial does."""
    observer = Observer(sim=sim)
    scenes: list[Scene] = []
    try:
        i = 0
        while len(scenes) < n:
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
    return scenes


def observer_support(obs) -> float:
    """Height of the plane the object rests on: the lowest point of its mesh at rest."""
    v = obs.object.vertices_obj @ obs.T_world_obj[:3, :3].T + obs.T_world_obj[:3, 3]
    return float(v[:, 2].min())


def load_or_observe(path: str | None, n: int, sim: str) -> list[Scene]:
    """The scenes from ``path`` (.npz) if it holds at least ``n``, else observed (and saved
    to ``path`` when given)."""
    if path and Path(path).is_file():
        d = np.load(path)
        scenes = []
        k = 0
        while f"{k}_p" in d and k < n:
            cloud = SurfaceCloud(d[f"{k}_p"], d[f"{k}_n"], d[f"{k}_u"], d[f"{k}_v"])
            scenes.append((str(d[f"{k}_cls"]), cloud, float(d[f"{k}_s"])))
            k += 1
        if len(scenes) == n:
            return scenes
    scenes = observe(n, sim)
    if path:
        data: dict[str, Any] = {}
        for k, (cls, c, s) in enumerate(scenes):
            data.update({f"{k}_cls": np.array(cls), f"{k}_s": np.array(s)})
            data.update({f"{k}_p": c.points_world, f"{k}_n": c.normals_world})
            data.update({f"{k}_u": c.uncertainty, f"{k}_v": c.surface_variation})
        np.savez(path, **data)
    return scenes


def planner_for(hand: str, overrides: tuple[str, ...] = ()):
    """A baseline trial's planner for ``hand``, from the configs in ``conf/`` (with
    ``overrides``, Hydra's ``key=value``)."""
    pm, infos = discover()
    settings = compose_settings(
        ["constraints=baseline", f"+gripper={hand}", "+sim=mujoco", *overrides]
    )
    return build_planner(settings, build_registry(pm, infos))


def plan(planner, cls: str, cloud: SurfaceCloud, support_z_m: float, seed: int):
    """Wall and CPU seconds of one planning (seeds to refined best), and its Generation."""
    ctx = ScoringContext(cloud, planner.gripper.spec, support_z_m, "handover", cls)
    weighted = {n: c for n, c in planner.criteria.items() if planner.weights.get(n, 0) > 0}
    scorer = Scorer(weighted, planner.weights, ctx)

    def accept(g) -> bool:
        return all(f(g, ctx) for f in planner.filters.values())

    t0, c0 = time.perf_counter(), time.process_time()
    gen = planner.sampler.generate(
        cloud, planner.gripper, support_z_m, None, scorer, accept, np.random.default_rng(seed)
    )
    return time.perf_counter() - t0, time.process_time() - c0, gen


class OneByOne:
    """A hand whose ``close_many`` is hidden, so the sampler closes with ``close_on``."""

    def __init__(self, hand) -> None:
        self._hand = hand

    def __getattr__(self, name: str):
        if name == "close_many":
            raise AttributeError(name)
        return getattr(self._hand, name)


def summary(gen, wall: float, cpu: float) -> dict[str, Any]:
    best = gen.best
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "closed": gen.n_closed,
        "rejected": dict(gen.rejected),
        "best": None if best is None else best.total,
        "T": None if best is None else best.grasp.T_world_gripper.tolist(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--sim", default="mujoco")
    ap.add_argument("--clouds", default=None, help="an .npz to read the clouds from or keep")
    ap.add_argument("--reference", action="store_true", help="also close one pose at a time")
    ap.add_argument(
        "--variant",
        action="append",
        default=[],
        help="also plan with the BarrettHand's config changed by this override (repeatable)",
    )
    ap.add_argument("--save", default=None, help="write the per-scene results (JSON)")
    ap.add_argument("--compare", default=None, help="an earlier --save file to print beside")
    args = ap.parse_args()
    scenes = load_or_observe(args.clouds, args.n, args.sim)
    planners = {h: planner_for(h) for h in HANDS}
    runs = dict(planners)
    for override in args.variant:
        runs[f"barrett[{override}]"] = planner_for("barrett", (override,))
    if args.reference:
        for h, p in planners.items():
            if hasattr(p.gripper, "close_many"):
                runs[f"{h}-1by1"] = _with_gripper(p, OneByOne(p.gripper))
    setup = {}
    for name, planner in runs.items():  # one-time set-up: meshes, geometry, grids
        t0 = time.perf_counter()
        plan(planner, *scenes[0], 0)
        setup[name] = time.perf_counter() - t0
    load0 = os.getloadavg()
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in runs}
    for k, (cls, cloud, support) in enumerate(scenes):
        for name, planner in runs.items():
            wall, cpu, gen = plan(planner, cls, cloud, support, k)
            results[name].append({"class": cls, **summary(gen, wall, cpu)})
    load1 = os.getloadavg()
    report(scenes, results, setup, (load0, load1))
    if args.save:
        Path(args.save).write_text(json.dumps(results))
    if args.compare:
        compare(results, json.loads(Path(args.compare).read_text()))


def _with_gripper(planner, gripper):
    from dataclasses import replace

    return replace(planner, gripper=gripper)


def report(scenes, results, setup, loads) -> None:
    n = len(scenes)
    print(
        f"{n} scenes ({', '.join(sorted({s[0] for s in scenes}))}); "
        f"{os.cpu_count()} CPUs, load average {loads[0][0]:.1f} before, {loads[1][0]:.1f} after"
    )
    peer = statistics.median(r["wall_s"] for r in results["panda"])
    peer_cpu = statistics.median(r["cpu_s"] for r in results["panda"])
    print(
        "run            median s  p90 s  x panda  cpu med s  x panda  set-up s  "
        "closed/scene  found  rejected"
    )
    for name, rows in results.items():
        wall = sorted(r["wall_s"] for r in rows)
        cpu = statistics.median(r["cpu_s"] for r in rows)
        med = statistics.median(wall)
        p90 = wall[min(len(wall) - 1, int(0.9 * len(wall)))]
        rejected: Counter[str] = Counter()
        for r in rows:
            rejected.update(r["rejected"])
        found = sum(r["best"] is not None for r in rows)
        closed = statistics.mean(r["closed"] for r in rows)
        print(
            f"{name:13s}  {med:8.3f}  {p90:5.2f}  {med / peer:7.2f}  {cpu:9.3f}  "
            f"{cpu / peer_cpu:7.2f}  {setup[name]:8.2f}  {closed:12.1f}  {found:2d}/{n}  "
            f"{dict(rejected.most_common())}"
        )
    print("best score per scene:")
    for name, rows in results.items():
        print(
            f"  {name:13s} "
            + " ".join("-" if r["best"] is None else f"{r['best']:.3f}" for r in rows)
        )
    for name in results:
        if name.endswith("-1by1"):
            hand = name[: -len("-1by1")]
            same = sum(_same(a, b) for a, b in zip(results[hand], results[name], strict=True))
            print(f"{hand}: batched and one-by-one closing give the same best grasp on {same}/{n}")


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a["best"] == b["best"] and a["T"] == b["T"] and a["rejected"] == b["rejected"]


def compare(results, earlier) -> None:
    print("against the earlier run (best score, closed, rejections; same = identical best grasp):")
    for name, rows in results.items():
        if name not in earlier:
            continue
        old = earlier[name][: len(rows)]
        same = sum(_same(a, b) for a, b in zip(rows, old, strict=False))
        t_old = statistics.median(r["wall_s"] for r in old)
        t_new = statistics.median(r["wall_s"] for r in rows)
        print(
            f"  {name}: same {same}/{len(old)}; median wall {t_old:.3f} s then, {t_new:.3f} s now"
        )
        for a, b in zip(rows, old, strict=False):
            if not _same(a, b):
                print(f"    {a['class']}: best {b['best']} -> {a['best']}")
                print(f"      rejected {b['rejected']} -> {a['rejected']}")


if __name__ == "__main__":
    main()
