"""The Franka Panda in one PyBullet client: loading, joint indices, teleport, motors, fingers.

:class:`PybulletPanda` is the one place of the PyBullet backend that knows the Panda's joint
and link names, its motor gains and efforts and, in its "hand" section, the two finger joints
(PyBullet ignores the URDF's ``mimic`` tag, so both are commanded), their friction and their
force. A hand mounted from a description replaces that section.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import (
    invert,
    make_pose,
    matrix_from_quat_xyzw,
    rotation_angle_rad,
)
from taskgrasp_core.types import SceneLayout
from taskgrasp_plugins.simulators.common import (
    ARM_JOINTS,
    FINGER_JOINTS,
    HAND_LINK,
    HOME_Q,
    panda_urdf_path,
)
from taskgrasp_plugins.simulators.pybullet_kinematics import PandaChain
from taskgrasp_plugins.simulators.pybullet_scene import PybulletClient

Float = NDArray[np.float64]

# Arm motors: the URDF's effort limits (N m) and PyBullet position-control gains.
ARM_EFFORT_NM: tuple[float, ...] = (87.0,) * 4 + (12.0,) * 3
ARM_POSITION_GAIN = 0.3
ARM_VELOCITY_GAIN = 1.0
# The URDF's finger effort (N), used whenever no grip force is asked for (parking, width moves).
FINGER_EFFORT_N = 20.0
FINGER_SPEED_M_S = 0.2


@functools.cache
def panda_chain() -> PandaChain:
    """The Panda's base-to-hand chain from the URDF PyBullet loads (parsed once)."""
    return PandaChain(panda_urdf_path(), ARM_JOINTS, HAND_LINK)


class PybulletPanda:
    """The Panda loaded with a fixed base on the table top of ``layout``.

    ``chain`` is the numpy kinematic chain with its ``T_world_base`` measured from PyBullet
    after loading, so its forward kinematics match ``getLinkState`` to rounding.
    """

    def __init__(self, client: PybulletClient, layout: SceneLayout) -> None:
        self.client = client
        self.body = int(
            client.call(
                "loadURDF",
                str(panda_urdf_path()),
                basePosition=(0.0, 0.0, layout.table_top_z_m),
                useFixedBase=True,
            )
        )
        infos = [
            client.call("getJointInfo", self.body, j)
            for j in range(client.call("getNumJoints", self.body))
        ]
        joints = {i[1].decode(): i[0] for i in infos}
        links = {i[12].decode(): i[0] for i in infos}
        self.arm_idx: list[int] = [joints[n] for n in ARM_JOINTS]
        self.finger_idx: list[int] = [joints[n] for n in FINGER_JOINTS]
        self.hand_idx: int = links[HAND_LINK]
        # Place the numpy chain's base exactly where PyBullet put the URDF root, measured.
        self.chain = copy.copy(panda_chain())  # own T_world_base, shared joint data
        self.chain.T_world_base = np.eye(4)
        self.set_arm(HOME_Q)
        self.chain.T_world_base = self.hand_T() @ invert(self.chain.fk(HOME_Q))
        self.set_arm([0.0] * 7)

    # -- arm ----------------------------------------------------------------------------------

    def set_arm(self, q: Sequence[float], fingers_m: float | None = None) -> None:
        """Teleport the arm (and optionally the fingers) to joint positions, at rest."""
        for j, v in zip(self.arm_idx, q, strict=True):
            self.client.call("resetJointState", self.body, j, float(v), 0.0)
        if fingers_m is not None:
            self.set_fingers([fingers_m] * len(self.finger_idx))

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
        """Whether every arm and finger joint position and velocity is finite."""
        states = self.client.call("getJointStates", self.body, self.arm_idx + self.finger_idx)
        return all(math.isfinite(s[0]) and math.isfinite(s[1]) for s in states)

    def touching(self, other: int, distance_m: float = 0.0) -> bool:
        """Whether any robot link is within ``distance_m`` of body ``other`` (no stepping)."""
        return bool(self.client.call("getClosestPoints", self.body, other, distance_m))

    def in_contact(self, other: int) -> bool:
        """Whether the last step left any robot-``other`` contact point."""
        return bool(self.client.call("getContactPoints", self.body, other))

    # -- hand: the Panda's two fingers ----------------------------------------------------------

    def set_finger_friction(self, lateral: float, spinning_m: float) -> None:
        """Friction of the finger pads (Bullet multiplies it with the other body's)."""
        for j in self.finger_idx:
            self.client.call(
                "changeDynamics", self.body, j, lateralFriction=lateral, spinningFriction=spinning_m
            )

    def finger_q(self) -> list[float]:
        """Each finger joint's opening (m)."""
        states = self.client.call("getJointStates", self.body, self.finger_idx)
        return [float(s[0]) for s in states]

    def set_fingers(self, each_m: Sequence[float]) -> None:
        """Teleport the finger joints to ``each_m``, at rest."""
        for j, v in zip(self.finger_idx, each_m, strict=True):
            self.client.call("resetJointState", self.body, j, float(v), 0.0)

    def command_fingers(
        self,
        each_m: float,
        force_n: float = FINGER_EFFORT_N,
        max_speed_m_s: float = FINGER_SPEED_M_S,
    ) -> None:
        """Drive both finger joints (PyBullet ignores the URDF mimic) to ``each_m``."""
        for j in self.finger_idx:
            self.client.call(
                "setJointMotorControl2",
                self.body,
                j,
                self.client.p.POSITION_CONTROL,
                targetPosition=float(each_m),
                force=float(force_n),
                maxVelocity=float(max_speed_m_s),
            )

    def finger_width_m(self) -> float:
        """Current opening between the pads (sum of both finger joints)."""
        return float(sum(self.finger_q()))

    def finger_contacts_world(self, other: int) -> Float:
        """Contact points (world, m) between the finger links and body ``other``: (N, 3)."""
        pts = [
            c[6]
            for j in self.finger_idx
            for c in self.client.call("getContactPoints", self.body, other, linkIndexA=j)
        ]
        return np.asarray(pts, dtype=np.float64).reshape(-1, 3)
