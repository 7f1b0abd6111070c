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

from taskgrasp_core.errors import SimulationError, UnreachableError
from taskgrasp_core.geometry import invert, make_pose, transform_points
from taskgrasp_core.types import (
    ExecutionProtocol,
    Grasp,
    GripperSpec,
    Keypoints3D,
    ObjectModel,
    SceneLayout,
    SceneSpec,
)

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


def check_object_placement(scene: SceneSpec, max_reach_m: float, max_penetration_m: float) -> None:
    """Reject an object pose out of the arm's reach or sunk into the support.

    The centre of mass must lie within ``max_reach_m`` of the base axis, and the lowest hull
    vertex at most ``max_penetration_m`` below the surface under it (the tray floor inside the
    tray's footprint, the table top elsewhere). Raises :class:`UnreachableError`, naming the
    config key of the limit.
    """
    obj, T = scene.object, scene.T_world_obj
    com = transform_points(T, obj.com_obj[None])[0]
    r_m = float(np.hypot(com[0], com[1]))
    if r_m > max_reach_m:
        raise UnreachableError(
            f"object centre of mass is {r_m:.3f} m from the Panda's base axis; the backend "
            f"accepts at most sim.max_reach_m = {max_reach_m:.3f} m"
        )
    pts = transform_points(T, np.vstack(obj.collision_hulls))
    low = pts[int(np.argmin(pts[:, 2]))]
    surface = surface_below(scene.layout, float(low[0]), float(low[1]))
    depth_m = surface - float(low[2])
    if depth_m > max_penetration_m:
        raise UnreachableError(
            f"object's lowest collision vertex is {depth_m * 1000:.1f} mm below the surface "
            f"under it (z = {surface:.3f} m); at most sim.max_penetration_m = "
            f"{max_penetration_m * 1000:.1f} mm is accepted"
        )


def surface_below(layout: SceneLayout, x_m: float, y_m: float) -> float:
    """Height of the support under (x, y): the tray floor inside the tray, else the table."""
    cx, cy = layout.tray_center_xy_m
    lx, ly = layout.tray_size_m
    if abs(x_m - cx) <= lx / 2 and abs(y_m - cy) <= ly / 2:
        return layout.support_z_m
    return layout.table_top_z_m


def keypoints_at(obj: ObjectModel, T_world_obj: Float) -> Keypoints3D:
    """Ground-truth keypoints of ``obj`` placed at ``T_world_obj`` (confidence 1)."""
    return Keypoints3D(
        names=tuple(obj.keypoint_names),
        positions_world=transform_points(T_world_obj, obj.keypoints_obj),
        links=tuple((int(a), int(b)) for a, b in obj.keypoint_links),
        confidence=np.ones(len(obj.keypoint_names)),
    )


def approach_opening_m(grasp: Grasp, gripper: GripperSpec) -> float:
    """Opening of the hand during transit and approach: the planner's pre-shape, or fully open
    when the grasp has none; never beyond the gripper's range."""
    q = grasp.pregrasp_joint_positions
    if q is None:
        q = gripper.posture(gripper.open_amplitudes())
    lim = gripper.limits
    return float(np.clip(q, lim[:, 0], lim[:, 1])[:2].sum())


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
