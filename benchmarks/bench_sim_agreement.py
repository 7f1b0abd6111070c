"""Verdict agreement between the PyBullet and MuJoCo backends on 20 fixed box grasps.

Run: ``.venv/bin/python benchmarks/bench_sim_agreement.py`` (about a minute on 2 cores).

Each grasp is a top-down Panda grasp on a 3 x 12 x 4 cm, 0.15 kg box, varied in the TCP offset
along the box, the lateral offset across it, the approach tilt about the closing axis and the
box yaw; some are good, some bad by construction (off the end, beside the box, too steep).
Both engines execute each with the paper's protocol (lift 10 cm, hold 10 s) and the script
prints the fraction of matching verdicts and every disagreement with both reasons. The lead
may swap these for grasps planned by the full pipeline.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from taskgrasp_core.geometry import make_pose, rot_z, rotation_about, transform_points
from taskgrasp_core.types import (
    ExecutionProtocol,
    ExecutionResult,
    Grasp,
    ObjectModel,
    SceneLayout,
    SceneSpec,
)
from taskgrasp_plugins.grippers.panda_spec import panda_grasp, panda_gripper_spec
from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend
from taskgrasp_plugins.simulators.pybullet_panda import PybulletPandaBackend

BOX_SIZE_M = (0.03, 0.12, 0.04)
BOX_MASS_KG = 0.15
LAYOUT = SceneLayout()
R_TOP_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def box_object(mu: float = 0.8) -> ObjectModel:
    """The contract suite's box: origin at the bottom face's centre, one hull, one part."""
    sx, sy, sz = BOX_SIZE_M
    V = np.array([[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (0, sz)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            n = np.cross(V[tri[1]] - V[tri[0]], V[tri[2]] - V[tri[0]])
            faces.append(tri if n @ (V[tri[0]] - V.mean(0)) > 0 else (tri[0], tri[2], tri[1]))
    return ObjectModel(
        "box", "bench", V, np.array(faces), ("body",), np.zeros(len(faces), dtype=np.int64),
        ("end_a", "end_b"), np.array([[0, -sy / 2, sz / 2], [0, sy / 2, sz / 2]], float),
        ((0, 1),), (V.copy(),), np.array([mu]), BOX_MASS_KG, np.array([0, 0, sz / 2]),
        BOX_MASS_KG / 12 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2]),
        np.array([[0.8, 0.2, 0.2, 1.0]]),
    )  # fmt: skip


def box_scene(yaw_rad: float) -> SceneSpec:
    """The box 1 mm above the tray floor at the tray centre, turned ``yaw_rad``."""
    x, y = LAYOUT.tray_center_xy_m
    T = make_pose(rot_z(yaw_rad), (x, y, LAYOUT.support_z_m + 0.001))
    return SceneSpec(LAYOUT, box_object(), T)


@dataclass(frozen=True)
class BoxGrasp:
    """A grasp on the box in its own terms.

    along_m: TCP offset along the box's long (y) axis; lateral_m: offset across it (x);
    tilt_deg: approach tilt about the closing axis; yaw_deg: box yaw on the tray;
    height_m: TCP height above the tray floor.
    """

    along_m: float
    lateral_m: float
    tilt_deg: float
    yaw_deg: float
    height_m: float = 0.025

    def grasp(self, T_world_obj: np.ndarray) -> Grasp:
        p = transform_points(T_world_obj, np.array([[self.lateral_m, self.along_m, 0.0]]))[0]
        p[2] = LAYOUT.support_z_m + self.height_m
        R = (
            T_world_obj[:3, :3]
            @ R_TOP_DOWN
            @ rotation_about((0, 1, 0), math.radians(self.tilt_deg))
        )
        empty = np.zeros((0, 3))
        return panda_grasp(make_pose(R, p), BOX_SIZE_M[0], empty, empty, empty)

    def label(self) -> str:
        return (
            f"along={self.along_m * 100:+.1f}cm lat={self.lateral_m * 100:+.1f}cm "
            f"tilt={self.tilt_deg:+.0f}deg yaw={self.yaw_deg:+.0f}deg z={self.height_m * 100:.1f}cm"
        )


GRASPS: tuple[BoxGrasp, ...] = (
    # centred and near-centred: good
    BoxGrasp(0.0, 0.0, 0, 0),
    BoxGrasp(0.0, 0.0, 0, 45),
    BoxGrasp(0.03, 0.0, 0, -30),
    BoxGrasp(-0.045, 0.0, 0, 90),
    BoxGrasp(0.0, 0.005, 0, 20),
    BoxGrasp(0.0, 0.0, 20, 0),
    BoxGrasp(0.02, 0.0, -30, 60),
    BoxGrasp(0.0, 0.0, 0, 0, height_m=0.035),
    # near the end: the pads overhang the end face
    BoxGrasp(0.055, 0.0, 0, 0),
    BoxGrasp(-0.06, 0.0, 0, 30),
    BoxGrasp(0.068, 0.0, 0, 0),
    # off the end / beside the box / on air: bad
    BoxGrasp(0.085, 0.0, 0, 0),
    BoxGrasp(0.0, 0.06, 0, 0),
    BoxGrasp(0.0, -0.05, 0, 45),
    BoxGrasp(0.0, 0.03, 0, 0),
    # steep tilts and low TCP: marginal
    BoxGrasp(0.0, 0.0, 45, 0),
    BoxGrasp(0.0, 0.0, 60, 30),
    BoxGrasp(0.0, 0.0, 0, 0, height_m=0.005),
    BoxGrasp(0.0, 0.0, 0, 0, height_m=0.05),
    BoxGrasp(0.04, 0.012, 15, -60),
)


def run(backend: Any, g: BoxGrasp, protocol: ExecutionProtocol) -> ExecutionResult:
    T = backend.reset(box_scene(math.radians(g.yaw_deg)), seed=0).T_world_obj
    return backend.execute(g.grasp(T), panda_gripper_spec(), protocol)


def main(argv: list[str]) -> int:
    protocol = ExecutionProtocol()
    noise = {"enabled": False}
    engines = {"pybullet": PybulletPandaBackend(depth_noise=noise),
               "mujoco": MujocoPandaBackend(depth_noise=noise)}  # fmt: skip
    agree = 0
    disagreements = []
    t0 = time.perf_counter()
    print(f"{'#':>2}  {'grasp':58s} {'pybullet':28s} {'mujoco':28s}")
    for i, g in enumerate(GRASPS):
        res = {k: run(b, g, protocol) for k, b in engines.items()}
        a, m = res["pybullet"], res["mujoco"]
        same = a.stable == m.stable
        agree += same
        mark = " " if same else "!"
        print(f"{i:2d}{mark} {g.label():58s} {a.reason[:28]:28s} {m.reason[:28]:28s}")
        if not same:
            disagreements.append((i, g, a, m))
    for b in engines.values():
        b.close()
    n = len(GRASPS)
    print(f"\nverdicts agree on {agree}/{n} = {agree / n:.0%} of the grasps "
          f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    for i, g, a, m in disagreements:
        print(f"  #{i} {g.label()}\n     pybullet: {a.reason}\n     mujoco:   {m.reason}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main(sys.argv[1:]))
