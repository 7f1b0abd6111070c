"""The best candidates of a trial drawn with their hand's own geometry on the fused cloud
(``candidates.png``): what a user looks at to see why a grasp was chosen."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from taskgrasp_core.files import write_atomic
from taskgrasp_core.hands import hand_points_world
from taskgrasp_core.records import TrialRecord

COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd")


def write_candidates_png(record: TrialRecord, path: Path, n: int = 5) -> bool:
    """Draw the refined best and the next ``n - 1`` candidates by score; False if there is
    nothing to draw (no cloud, no candidate or no hand)."""
    if record.cloud is None or not len(record.cloud) or record.gripper is None:
        return False
    grasps = []
    if record.best is not None:
        grasps.append(record.best)
    for c in sorted(record.candidates, key=lambda c: c.total, reverse=True):
        if len(grasps) >= n:
            break
        if record.best is None or c.grasp is not record.best.grasp:
            grasps.append(c)
    if not grasps:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cloud = record.cloud.points_world
    stride = max(1, len(cloud) // 4000)
    centre = cloud.mean(axis=0)
    fig = plt.figure(figsize=(3.2 * len(grasps), 3.6), dpi=110)
    r = max(0.08, float(np.abs(cloud - centre).max()) + 0.03)
    for i, sg in enumerate(grasps):
        ax = fig.add_subplot(1, len(grasps), i + 1, projection="3d")
        ax.scatter(*cloud[::stride].T, s=1, c="0.45", depthshade=False)
        g = sg.grasp
        pts = hand_points_world(record.gripper, g.joint_positions, g.T_world_gripper)
        pts = pts[np.linalg.norm(pts - centre, axis=1) < 2 * r][::3]
        colour = COLOURS[i % len(COLOURS)]
        ax.scatter(*pts.T, s=0.5, c=colour, alpha=0.35)
        ax.scatter(*g.contacts_world.T, s=40, c="k", marker="x")
        ax.set(xlim=(centre[0] - r, centre[0] + r), ylim=(centre[1] - r, centre[1] + r))
        ax.set(zlim=(centre[2] - r, centre[2] + r))
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        ax.view_init(elev=30, azim=-60)
        name = "best, refined" if i == 0 and record.best is not None else f"candidate {i}"
        terms = " ".join(f"{k[:4]} {v:.2f}" for k, v in sg.terms.items() if v is not None)
        ax.set_title(f"{name}: {sg.total:.2f}\n{terms}", fontsize=8)
    s = record.settings
    fig.suptitle(
        f"{s.object.name} / {s.task} / {record.gripper.name}: best {len(grasps)} candidates"
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    write_atomic(path, buf.getvalue())  # a crash mid-write leaves no half picture
    return True
