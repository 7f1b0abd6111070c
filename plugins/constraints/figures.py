"""Heatmaps of the task models in the style of the paper's Figs. 3-4.

One PNG per class: a row per task. The first column is the exemplar (good grasp points blue,
the rest grey, keypoints green, the x/y/z axes of each keypoint frame red/green/blue); the next
three are unseen random instances, observed as in a trial, coloured by T_i (dark: 0, yellow: 1).

Run: ``.venv/bin/python -m taskgrasp_plugins.constraints.figures docs/figures`` (needs MuJoCo).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from taskgrasp_plugins.constraints.exemplar import EXEMPLAR_PARTS, EXEMPLARS_DIR, load_exemplar
from taskgrasp_plugins.constraints.keypoint_frames import frame_kind_for, link_frame
from taskgrasp_plugins.constraints.observe import Observer
from taskgrasp_plugins.constraints.task_model import load_model, model_path, score_points

INSTANCE_SEEDS = (11, 12, 13)


def _axes_equal(ax, pts: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    c = 0.5 * (pts.min(0) + pts.max(0))
    r = 0.5 * float((pts.max(0) - pts.min(0)).max())
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_axis_off()


def class_figure(cls: str, out: Path, observer: Observer) -> Path:
    """Write ``<out>/task_model_<cls>.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(EXEMPLAR_PARTS[cls])
    seen = [
        observer.observe(
            [f"object={cls}", "object.instance=random", f"object.seed={s}", f"seed={s}"]
        )
        for s in INSTANCE_SEEDS
    ]
    fig = plt.figure(figsize=(16, 4 * len(tasks)))
    for row, task in enumerate(tasks):
        ex = load_exemplar(EXEMPLARS_DIR / f"{cls}__{task}.yaml")
        model = load_model(model_path(f"{cls}/{task}"))
        ax = fig.add_subplot(len(tasks), 4, 4 * row + 1, projection="3d")
        P = ex.points
        ax.scatter(*P[~ex.good].T, s=1, c="0.75", depthshade=False)
        ax.scatter(*P[ex.good].T, s=2, c="tab:blue", depthshade=False)
        ax.scatter(*ex.keypoints.T, s=40, c="tab:green", depthshade=False)
        for a, b in ex.links:
            for ref, other in ((a, b), (b, a)):
                kind = frame_kind_for(ex.keypoint_names, ex.keypoints, ref, other)
                fr, _ = link_frame(ex.keypoint_names, ex.keypoints, ref, other, kind, P)
                for k, col in enumerate(("r", "g", "b")):
                    end = fr.origin + 0.03 * fr.R[:, k]
                    ax.plot(*np.stack([fr.origin, end]).T, c=col, lw=1.5)
        ax.view_init(elev=55, azim=-60)
        _axes_equal(ax, P)
        ax.set_title(f"{cls} / {task}: exemplar ({', '.join(ex.parts)})", fontsize=10)
        for col, s in enumerate(seen):
            ts = score_points(model, s.cloud.points_world, s.keypoints_truth)
            ax = fig.add_subplot(len(tasks), 4, 4 * row + 2 + col, projection="3d")
            pts = s.cloud.points_world
            ax.scatter(*pts.T, s=2, c=ts.values, cmap="viridis", vmin=0, vmax=1, depthshade=False)
            ax.scatter(*s.keypoints_truth.positions_world.T, s=30, c="tab:green", depthshade=False)
            ax.view_init(elev=55, azim=-60)
            _axes_equal(ax, pts)
            ax.set_title(f"unseen random_{INSTANCE_SEEDS[col]}: T_i", fontsize=10)
    fig.tight_layout()
    path = out / f"task_model_{cls}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Write one heatmap PNG per class into the folder given (default docs/figures)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0] if args else "docs/figures")
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MUJOCO_GL", "egl")
    observer = Observer()
    try:
        for cls in EXEMPLAR_PARTS:
            print(class_figure(cls, out, observer))
    finally:
        observer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
