"""Engine-agnostic pieces shared by the Panda backends (MuJoCo and PyBullet).

Both backends execute the same protocol: these functions compute the hand waypoints and the
stability verdict, so the two engines differ only in physics.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import SimulationError
from taskgrasp_core.geometry import invert, make_pose
from taskgrasp_core.types import ExecutionProtocol, Grasp, GripperSpec

Float = NDArray[np.float64]

ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS: tuple[str, str] = ("panda_finger_joint1", "panda_finger_joint2")
HAND_LINK = "panda_hand"
# A comfortable configuration with the hand above the tray, pointing down, fingers along y.
HOME_Q: tuple[float, ...] = (0.0, -0.5, 0.0, -2.3, 0.0, 1.8, 0.785)
# Joint limits of pybullet_data's panda.urdf (rad).
ARM_LOWER: tuple[float, ...] = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
ARM_UPPER: tuple[float, ...] = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)
FINGER_MAX_M = 0.04  # each finger; 0.08 m opening


def panda_urdf_path() -> Path:
    """Path of the Franka Panda URDF shipped by pybullet_data (Apache-2.0)."""
    import pybullet_data

    path = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    if not path.is_file():
        raise SimulationError(f"pybullet_data has no Panda model at {path}; reinstall pybullet")
    return path


@dataclass(frozen=True)
class HandWaypoints:
    """Hand poses (``T_world_hand``) of the execution protocol, in order."""

    pregrasp: Float
    grasp: Float
    lifted: Float


def hand_waypoints(
    grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
) -> HandWaypoints:
    """Pre-grasp ``pregrasp_offset_m`` back along the approach axis, the grasp, and the lift.

    The lift raises the grasp pose by ``lift_height_m`` along world z, keeping orientation.
    """
    T_world_hand = grasp.T_world_gripper @ invert(gripper.T_hand_tcp)
    approach = grasp.T_world_gripper[:3, 2]
    pre = T_world_hand.copy()
    pre[:3, 3] -= protocol.pregrasp_offset_m * approach
    lifted = T_world_hand.copy()
    lifted[:3, 3] += (0.0, 0.0, protocol.lift_height_m)
    return HandWaypoints(pre, T_world_hand, lifted)


def approach_opening_m(grasp: Grasp, gripper: GripperSpec) -> float:
    """Opening of the hand during transit and approach: the planner's pre-shape, or fully open
    when the grasp has none; never beyond the gripper's range."""
    w = gripper.max_width_m if grasp.pregrasp_width_m is None else grasp.pregrasp_width_m
    return float(np.clip(w, gripper.min_width_m, gripper.max_width_m))


def interpolate_poses(T_a: Float, T_b: Float, step_m: float) -> list[Float]:
    """Straight-line poses from ``T_a`` to ``T_b`` (orientation kept from ``T_b``), at most
    ``step_m`` apart, excluding ``T_a`` and including ``T_b``."""
    d = np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])
    n = max(1, int(np.ceil(d / step_m)))
    out = []
    for i in range(1, n + 1):
        s = i / n
        out.append(make_pose(T_b[:3, :3], (1 - s) * T_a[:3, 3] + s * T_b[:3, 3]))
    return out


def stability_verdict(
    raise_m: float, fingers_touch_object: bool, protocol: ExecutionProtocol
) -> tuple[bool, str]:
    """Stable = still between the fingers and raised at least ``success_min_raise_m``."""
    if not fingers_touch_object:
        return False, f"dropped: no finger contact at the end (raised {raise_m * 100:.1f} cm)"
    if raise_m < protocol.success_min_raise_m:
        return False, (
            f"slipped: raised {raise_m * 100:.1f} cm < {protocol.success_min_raise_m * 100:.1f} cm"
        )
    return True, f"held: raised {raise_m * 100:.1f} cm"


def headless_gl() -> None:
    """Default MuJoCo to EGL off-screen rendering unless the user chose a backend."""
    os.environ.setdefault("MUJOCO_GL", "egl")
