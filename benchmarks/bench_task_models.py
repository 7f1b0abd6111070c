"""Task models on unseen instances: where do the 45 seeds drawn from T_i land? And how fast?

Run: ``.venv/bin/python benchmarks/bench_task_models.py [--n 50] [--sim mujoco]``.

**Generalisation** (issue 7, item 7). For every class, ``--n`` random instances (``object.seed``
0, 1, ...; the exemplars are canonical_0, so none was used for fitting; a seed whose instance the
generator rejects is skipped and counted) are placed on the tray with a random yaw and observed
as in a trial: four views, the default fusion, ground-truth keypoints. Each shipped model of the
class, and the screwdriver's tool-use model on the brush and the dustpan (H2), scores the cloud;
45 seeds are drawn with probability T_i as the sampler draws them, and each seed is labelled
with the part of the nearest mesh triangle. A seed is *correct* on a part where one fingertip
meets the judge's rule on its own: the rule's required parts if it has any (tool use: the
handle; pour: the cup's handle), else its allowed parts (handover: everything but the handle).
Target: >= 95 % for every pair. Both our model (background mixtures, the default) and the
paper's (good points only, ``background: false``, fitted here from the same exemplars) are
reported.

**Speed** (item 10). Scoring 50k points with every mixture of a class (target <= 50 ms) and
fitting one model (target <= 2 s), each beside a peer measured in the same run: a KD-tree
nearest-neighbour query of the same 50k points (what P2 and P3 already do per trial).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

os.environ.setdefault("MUJOCO_GL", "egl")

from taskgrasp_core.geometry import invert, transform_points  # noqa: E402
from taskgrasp_plugins.constraints.exemplar import (  # noqa: E402
    EXEMPLAR_PARTS,
    EXEMPLARS_DIR,
    load_exemplar,
    part_labels,
)
from taskgrasp_plugins.constraints.observe import Observer  # noqa: E402
from taskgrasp_plugins.constraints.task_model import (  # noqa: E402
    fit_task_model,
    load_model,
    model_path,
    score_points,
)
from taskgrasp_plugins.grippers.sampling import SeedSampler  # noqa: E402
from taskgrasp_plugins.objects.suitability import SUITABILITY  # noqa: E402

TRANSFERS = {"brush": ["screwdriver/tool_use"], "dustpan": ["screwdriver/tool_use"]}


def correct_parts(class_name: str, task: str) -> set[str]:
    """Parts where one fingertip satisfies the judge's rule on its own."""
    rule = SUITABILITY[class_name][task]
    return set(rule.required or rule.allowed)


def pairs_for(class_name: str) -> list[tuple[str, str]]:
    """(model name, judged task) pairs scored on instances of ``class_name``."""
    own = [(f"{class_name}/{t}", t) for t in EXEMPLAR_PARTS[class_name]]
    return own + [(m, m.split("/")[1]) for m in TRANSFERS.get(class_name, [])]


def generalisation(n: int, sim: str) -> None:
    ours = {
        f"{c}/{t}": load_model(model_path(f"{c}/{t}"))
        for c in EXEMPLAR_PARTS
        for t in EXEMPLAR_PARTS[c]
    }
    paper = {
        name: fit_task_model(
            load_exemplar(EXEMPLARS_DIR / f"{name.replace('/', '__')}.yaml"), background=False
        )
        for name in ours
    }
    sampler = SeedSampler()
    observer = Observer(sim=sim)
    rows = []
    t0 = time.perf_counter()
    try:
        for cls in EXEMPLAR_PARTS:
            shares: dict[tuple[str, str], dict[str, list[float]]] = {
                p: {"ours": [], "paper": []} for p in pairs_for(cls)
            }
            seed, skipped = 0, 0
            while len(next(iter(shares.values()))["ours"]) < n:
                try:
                    seen = observer.observe(
                        [
                            f"object={cls}",
                            "object.instance=random",
                            f"object.seed={seed}",
                            f"seed={seed}",
                        ]
                    )
                except Exception as exc:  # a generator that rejects its parameters
                    skipped += 1
                    print(f"  {cls} seed {seed}: skipped ({type(exc).__name__}: {exc})"[:160])
                    seed += 1
                    continue
                pts = seen.cloud.points_world
                labels = np.array(
                    part_labels(seen.object, transform_points(invert(seen.T_world_obj), pts))
                )
                for (name, task), acc in shares.items():
                    ok = np.isin(labels, sorted(correct_parts(cls, task)))
                    for variant, models in (("ours", ours), ("paper", paper)):
                        ts = score_points(models[name], pts, seen.keypoints_truth)
                        idx = sampler.draw_seeds(seen.cloud, ts.values, np.random.default_rng(seed))
                        acc[variant].append(float(ok[idx].mean()))
                seed += 1
            for (name, task), acc in shares.items():
                rows.append((cls, name, task, acc, skipped))
                o, p = np.array(acc["ours"]), np.array(acc["paper"])
                print(
                    f"{cls:12s} {name:22s} ours {100 * o.mean():5.1f} % (min {100 * o.min():5.1f})"
                    f"  paper {100 * p.mean():5.1f} % (min {100 * p.min():5.1f})"
                    f"  [{len(o)} instances, {skipped} skipped, {time.perf_counter() - t0:.0f} s]",
                    flush=True,
                )
    finally:
        observer.close()
    print(
        "\n| class | model | task judged | ours: seeds on correct parts | paper's model "
        "| target >= 95 % |"
    )
    print("|---|---|---|---|---|---|")
    for cls, name, task, acc, _ in rows:
        o, p = 100 * np.array(acc["ours"]), 100 * np.array(acc["paper"])
        met = "met" if o.mean() >= 95 else "missed"
        print(
            f"| {cls} | {name} | {task} | {o.mean():.1f} (min {o.min():.0f}) | "
            f"{p.mean():.1f} (min {p.min():.0f}) | {met} |"
        )


def speed(sim: str) -> None:
    observer = Observer(sim=sim)
    try:
        seen = {c: observer.observe([f"object={c}", "seed=1"]) for c in EXEMPLAR_PARTS}
    finally:
        observer.close()
    rng = np.random.default_rng(0)
    print(
        "\n| class | score 50k points, all models (ms) | KD-tree query of 50k (ms) | ratio "
        "| fit one model, slowest (s) |"
    )
    print("|---|---|---|---|---|")
    for cls, s in seen.items():
        base = s.cloud.points_world
        pts = base[rng.integers(0, len(base), 50_000)] + rng.normal(0, 0.0005, (50_000, 3))
        models = [load_model(model_path(f"{cls}/{t}")) for t in EXEMPLAR_PARTS[cls]]
        t_score, t_tree = [], []
        for _ in range(5):
            t = time.perf_counter()
            for m in models:  # every mixture of the class
                score_points(m, pts, s.keypoints_truth)
            t_score.append(time.perf_counter() - t)
            t = time.perf_counter()
            cKDTree(base).query(pts)
            t_tree.append(time.perf_counter() - t)
        fits = []
        for task in EXEMPLAR_PARTS[cls]:
            ex = load_exemplar(EXEMPLARS_DIR / f"{cls}__{task}.yaml")
            t = time.perf_counter()
            fit_task_model(ex)
            fits.append(time.perf_counter() - t)
        t_fit = max(fits)
        ms, mt = 1000 * statistics.median(t_score), 1000 * statistics.median(t_tree)
        print(f"| {cls} | {ms:.1f} | {mt:.1f} | {ms / mt:.2f} | {t_fit:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=50, help="unseen instances per class")
    ap.add_argument("--sim", default="mujoco")
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--skip-generalisation", action="store_true")
    args = ap.parse_args()
    if not args.skip_generalisation:
        generalisation(args.n, args.sim)
    if not args.skip_speed:
        speed(args.sim)


if __name__ == "__main__":
    sys.exit(main())
