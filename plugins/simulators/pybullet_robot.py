"""The Franka Panda in one PyBullet client: loading, joint indices, teleport, motors, its hand.

:class:`PybulletPanda` is the one place of the PyBullet backend that knows the arm's joint
and link names and its motor gains and efforts. Its hand is mounted from the scene's
description (:func:`~taskgrasp_plugins.simulators.hand_mount.mounted_urdf`: panda.urdf with
the hand's tree on ``panda_link8``) or is panda.urdf's own Franka Hand when the scene names
none; ``hand`` is its driver (:mod:`~taskgrasp_plugins.simulators.pybullet_hand`), and the
numpy chain and the IK target the hand's root link.
"""

from __future__ import annotations

import copy
import functools
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import (
    invert,
    make_pose,
    matrix_from_quat_xyzw,
    rotation_angle_rad,
)
from taskgrasp_core.types import GripperSpec, SceneLayout
from taskgrasp_plugins.simulators.common import (
    ARM_JOINTS,
    HAND_LINK,
    HOME_Q,
    panda_urdf_path,
)
from taskgrasp_plugins.simulators.hand_mount import mounted_urdf
from taskgrasp_plugins.simulators.pybullet_hand import (
    PybulletHandServos,
    PybulletPandaFingers,
    make_hand_driver,
)
from taskgrasp_plugins.simulators.pybullet_kinematics import PandaChain
from taskgrasp_plugins.simulators.pybullet_scene import PybulletClient

Float = NDArray[np.float64]

# Arm motors: the URDF's effort limits (N m) and PyBullet position-control gains.
ARM_EFFORT_NM: tuple[float, ...] = (87.0,) * 4 + (12.0,) * 3
ARM_POSITION_GAIN = 0.3
ARM_VELOCITY_GAIN = 1.0


@functools.cache
def panda_chain() -> PandaChain:
    """The Panda's base-to-hand chain from the URDF PyBullet loads (parsed once)."""
    return PandaChain(panda_urdf_path(), ARM_JOINTS, HAND_LINK)


class PybulletPanda:
    """The Panda loaded with a fixed base on the table top of ``layout``, with ``hand`` on its
    flange (None: panda.urdf's own Franka Hand).

    ``chain`` is the numpy kinematic chain from the base to the hand's root link (``panda_hand``
    without a description), with its ``T_world_base`` measured from PyBullet after loading, so
    its forward kinematics match ``getLinkState`` to rounding. ``hand`` drives the hand's joints.
    """

    def __init__(
        self, client: PybulletClient, layout: SceneLayout, hand: GripperSpec | None = None
    ) -> None:
        self.client = client
        base = (0.0, 0.0, layout.table_top_z_m)
        if hand is None:
            self.body = int(
                client.call(
                    "loadURDF", str(panda_urdf_path()), basePosition=base, useFixedBase=True
                )
            )
            tip = HAND_LINK
            chain = panda_chain()
        else:
            # PyBullet loads URDF files only; the text names its meshes by absolute path.
            with tempfile.TemporaryDirectory(prefix="taskgrasp_hand_") as tmp:
                path = Path(tmp) / f"panda_{hand.name}.urdf"
                path.write_text(mounted_urdf(panda_urdf_path(), hand))
                self.body = int(
                    client.call("loadURDF", str(path), basePosition=base, useFixedBase=True)
                )
                tip = hand.root_link
                chain = PandaChain(path, ARM_JOINTS, tip)
        infos = [
            client.call("getJointInfo", self.body, j)
            for j in range(client.call("getNumJoints", self.body))
        ]
        joints = {i[1].decode(): i[0] for i in infos}
        links = {i[12].decode(): i[0] for i in infos}
        self.arm_idx: list[int] = [joints[n] for n in ARM_JOINTS]
        self.hand_idx: int = links[tip]
        self.hand: PybulletPandaFingers | PybulletHandServos = make_hand_driver(
            client, self.body, links, joints, hand
        )
        # Every movable joint besides the arm, in index order (the hand's, and any the URDF
        # has beyond its description), with its URDF limits: PyBullet's IK takes all of them.
        self.other_idx: list[int] = [
            i[0] for i in infos if i[2] != client.p.JOINT_FIXED and i[0] not in self.arm_idx
        ]
        self.other_lower: list[float] = [float(infos[j][8]) for j in self.other_idx]
        self.other_upper: list[float] = [float(infos[j][9]) for j in self.other_idx]
        # Place the numpy chain's base exactly where PyBullet put the URDF root, measured.
        self.chain = copy.copy(chain)  # own T_world_base, shared joint data
        self.chain.T_world_base = np.eye(4)
        self.set_arm(HOME_Q)
        self.chain.T_world_base = self.hand_T() @ invert(self.chain.fk(HOME_Q))
        self.set_arm([0.0] * 7)

    # -- arm ----------------------------------------------------------------------------------

    def set_arm(self, q: Sequence[float], hand_q: Sequence[float] | Float | None = None) -> None:
        """Teleport the arm (and optionally the hand, to posture ``hand_q``), at rest."""
        for j, v in zip(self.arm_idx, q, strict=True):
            self.client.call("resetJointState", self.body, j, float(v), 0.0)
        if hand_q is not None:
            self.hand.teleport(hand_q)

    def hold_arm(self, q: Sequence[float]) -> None:
        """Position-control the arm toward ``q`` with the URDF's effort limits."""
        self.client.call(
            "setJointMotorControlArray",
            self.body,
            self.arm_idx,
            self.client.p.POSITION_CONTROL,
            targetPositions=[float(v) for v in q],
            forces=list(ARM_EFFORT_NM),
            positionGains=[ARM_POSITION_GAIN] * 7,
            velocityGains=[ARM_VELOCITY_GAIN] * 7,
        )

    def arm_q(self) -> Float:
        """Current arm joint angles (rad)."""
        states = self.client.call("getJointStates", self.body, self.arm_idx)
        return np.array([s[0] for s in states])

    def arm_states(self) -> list[tuple[float, float]]:
        """(position, velocity) of every arm joint, for saving and restoring."""
        states = self.client.call("getJointStates", self.body, self.arm_idx)
        return [(float(s[0]), float(s[1])) for s in states]

    def restore_arm(self, states: Sequence[tuple[float, float]]) -> None:
        """Put back what :meth:`arm_states` returned."""
        for j, (q, v) in zip(self.arm_idx, states, strict=True):
            self.client.call("resetJointState", self.body, j, q, v)

    def hand_T(self) -> Float:
        """``T_world_hand`` of the simulated joint state (PyBullet's link frame)."""
        st = self.client.call(
            "getLinkState", self.body, self.hand_idx, computeForwardKinematics=True
        )
        return make_pose(matrix_from_quat_xyzw(st[5]), st[4])

    def pose_error(self, T_target: Float) -> tuple[float, float]:
        """Hand-pose error (m, rad) of the *simulated* joint state."""
        T = self.hand_T()
        return (
            float(np.linalg.norm(T[:3, 3] - T_target[:3, 3])),
            rotation_angle_rad(T[:3, :3], T_target[:3, :3]),
        )

    def joints_finite(self) -> bool:
        """Whether every arm and hand joint position and velocity is finite."""
        states = self.client.call("getJointStates", self.body, self.arm_idx + self.other_idx)
        return all(math.isfinite(s[0]) and math.isfinite(s[1]) for s in states)

    def touching(self, other: int, distance_m: float = 0.0) -> bool:
        """Whether any robot link is within ``distance_m`` of body ``other`` (no stepping)."""
        return bool(self.client.call("getClosestPoints", self.body, other, distance_m))

    def in_contact(self, other: int) -> bool:
        """Whether the last step left any robot-``other`` contact point."""
        return bool(self.client.call("getContactPoints", self.body, other))

    def other_q(self) -> list[float]:
        """Positions of the movable joints besides the arm (``other_idx``)."""
        states = self.client.call("getJointStates", self.body, self.other_idx)
        return [float(st[0]) for st in states]
