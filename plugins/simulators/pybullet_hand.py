"""The hand on the PyBullet Panda: one driver per hand structure, as in MuJoCo (``mujoco_hand``).

The robot (:class:`~taskgrasp_plugins.simulators.pybullet_robot.PybulletPanda`) loads the
hand's links from its description (``hand_mount.mounted_urdf``); what drives them is here:

* :class:`PybulletPandaFingers`: a parallel jaw (the Franka Hand) keeps the two-finger drive
  the backend always had: both prismatic joints position-controlled to the same opening
  (PyBullet ignores the URDF's ``<mimic>``), the speed limit of their motors shaping the close.
* :class:`PybulletHandServos`: any other described hand. Every actuated joint is a
  POSITION_CONTROL motor whose force limit is the description's (scaled so the fingers press
  with the grip force in use); every follower (``HandJoint.mimic``) is commanded each physics
  step to ``offset + multiplier * q_leader`` with its leader's force limit, since PyBullet has
  no joint coupling of its own.

Both expose the same calls to the backend: ``preshape_q``, ``open_fully``,
``set_force_limit``, ``command_preshape``, ``command_closing``, ``drive_followers``, ``q``,
``teleport``, ``set_friction``, ``contacts_world``. A hand's posture ``q`` follows
``GripperSpec.joints`` (the two finger joints for the Franka Hand of panda.urdf).

Nothing here imports pybullet; the client is the backend's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.types import Grasp, GripperSpec
from taskgrasp_plugins.simulators.common import FINGER_JOINTS, FINGER_MAX_M
from taskgrasp_plugins.simulators.execution import approach_opening_m
from taskgrasp_plugins.simulators.mujoco_hand import FINGER_BODIES, is_parallel_jaw
from taskgrasp_plugins.simulators.pybullet_scene import PybulletClient

Float = NDArray[np.float64]

# The URDF's finger effort (N), used whenever no grip force is asked for (parking, width moves).
FINGER_EFFORT_N = 20.0
FINGER_SPEED_M_S = 0.2
# Fraction of the close time over which a servo hand's closing target is ramped (as in
# MuJoCo): a target far inside the object from the first step would hit it at full force and
# knock a light object away. The Franka Hand needs no ramp: its motors' speed limit is one.
SERVO_CLOSE_RAMP = 0.6


class _HandDriver:
    """What both drivers share: joint and finger-link indices, friction, contacts, teleport."""

    #: fraction of the close time over which the backend ramps ``command_closing``'s ``s``
    close_ramp_fraction = 0.0

    def __init__(
        self,
        client: PybulletClient,
        body: int,
        joint_names: Sequence[str],
        fingers: Sequence[Sequence[str]],
        links: Mapping[str, int],
        joints: Mapping[str, int],
    ) -> None:
        self.client = client
        self.body = body
        self.joint_idx: list[int] = [joints[n] for n in joint_names]
        # one list of PyBullet link indices per finger (a link's index is its parent joint's)
        self.finger_links: list[list[int]] = [[links[n] for n in f] for f in fingers]

    def q(self) -> Float:
        """The hand's current joint vector (its description's joint order)."""
        states = self.client.call("getJointStates", self.body, self.joint_idx)
        return np.array([s[0] for s in states], dtype=np.float64)

    def teleport(self, q: Sequence[float] | Float) -> None:
        """Reset the hand's joints to ``q``, at rest (no stepping)."""
        for j, v in zip(self.joint_idx, q, strict=True):
            self.client.call("resetJointState", self.body, j, float(v), 0.0)

    def set_friction(self, lateral: float, spinning_m: float) -> None:
        """Friction of every finger link (Bullet multiplies it with the other body's)."""
        for links in self.finger_links:
            for link in links:
                self.client.call(
                    "changeDynamics",
                    self.body,
                    link,
                    lateralFriction=lateral,
                    spinningFriction=spinning_m,
                )

    def contacts_world(self, other: int) -> tuple[Float, tuple[bool, ...]]:
        """Contact points (world, m; (N, 3)) between the finger links and body ``other``, and
        which fingers touch it (one flag per finger)."""
        pts: list[Sequence[float]] = []
        touching: list[bool] = []
        for links in self.finger_links:
            n0 = len(pts)
            for link in links:
                pts.extend(
                    c[6]
                    for c in self.client.call("getContactPoints", self.body, other, linkIndexA=link)
                )
            touching.append(len(pts) > n0)
        return np.asarray(pts, dtype=np.float64).reshape(-1, 3), tuple(touching)

    def drive_followers(self) -> None:
        """Command the follower joints from their leaders (before each physics step)."""


class PybulletPandaFingers(_HandDriver):
    """The Franka Hand: both finger joints commanded to the same opening per finger.

    ``hand`` None is panda.urdf's own hand (the finger joints and links by their URDF names).
    """

    def __init__(
        self,
        client: PybulletClient,
        body: int,
        links: Mapping[str, int],
        joints: Mapping[str, int],
        hand: GripperSpec | None = None,
    ) -> None:
        names = FINGER_JOINTS if hand is None else hand.joint_names
        fingers = [[b] for b in FINGER_BODIES] if hand is None else [f.links for f in hand.fingers]
        super().__init__(client, body, names, fingers, links, joints)
        self.max_each_m = FINGER_MAX_M if hand is None else float(hand.limits[0, 1])
        self._force_n = FINGER_EFFORT_N
        self._open_each_m = self.max_each_m

    def preshape_q(self, grasp: Grasp, gripper: GripperSpec) -> Float:
        """Both fingers at half the grasp's pre-shape opening (fully open without one)."""
        each = approach_opening_m(grasp, gripper) / 2.0
        return np.full(len(self.joint_idx), each)

    def open_fully(self) -> None:
        """Teleport the fingers fully open and command that with the URDF's finger effort."""
        self.teleport([self.max_each_m] * len(self.joint_idx))
        self.command_fingers(self.max_each_m)

    def set_force_limit(self, force_n: float) -> None:
        """The force each finger presses with from the next command on."""
        self._force_n = float(force_n)

    def command_preshape(self, grasp: Grasp, gripper: GripperSpec) -> None:
        """Open to the grasp's pre-shape at the force limit; remember it for the close."""
        self._open_each_m = float(self.preshape_q(grasp, gripper)[0])
        self.command_fingers(self._open_each_m, force_n=self._force_n)

    def command_closing(self, s: float, close_time_s: float) -> None:
        """Opening a fraction ``s`` (0..1) of the way from the pre-shape to closed; the finger
        motors move at most fully open to closed in half ``close_time_s``, so commanding
        ``s = 1`` once is already a ramp."""
        s = min(max(s, 0.0), 1.0)
        self.command_fingers(
            self._open_each_m * (1.0 - s),
            force_n=self._force_n,
            max_speed_m_s=self.max_each_m / (0.5 * close_time_s),
        )

    def command_fingers(
        self,
        each_m: float,
        force_n: float = FINGER_EFFORT_N,
        max_speed_m_s: float = FINGER_SPEED_M_S,
    ) -> None:
        """Drive both finger joints (PyBullet ignores the URDF mimic) to ``each_m``."""
        for j in self.joint_idx:
            self.client.call(
                "setJointMotorControl2",
                self.body,
                j,
                self.client.p.POSITION_CONTROL,
                targetPosition=float(each_m),
                force=float(force_n),
                maxVelocity=float(max_speed_m_s),
            )

    def width_m(self) -> float:
        """Current opening between the pads (sum of both finger joints)."""
        return float(np.sum(self.q()))


class PybulletHandServos(_HandDriver):
    """A described hand: a position motor per actuated joint, followers driven every step.

    The description's ``kp``/``kv`` are MuJoCo servo gains (N m/rad, N m s/rad); PyBullet's
    POSITION_CONTROL is a velocity constraint with its own per-step gains, so here only the
    force limits (and the URDF's joint speed limits) carry over. Closing drives the closing
    eigengrasp from the pre-shape to the end of its range, the others held, so each motor
    saturates at its force limit on the object.
    """

    close_ramp_fraction = SERVO_CLOSE_RAMP

    def __init__(
        self,
        client: PybulletClient,
        body: int,
        links: Mapping[str, int],
        joints: Mapping[str, int],
        hand: GripperSpec,
    ) -> None:
        super().__init__(
            client, body, hand.joint_names, [f.links for f in hand.fingers], links, joints
        )
        self.hand = hand
        names = hand.joint_names
        self.actuated = [i for i, j in enumerate(hand.joints) if j.mimic is None]
        self.followers = [i for i, j in enumerate(hand.joints) if j.mimic is not None]
        self.leaders = [names.index(str(hand.joints[i].mimic)) for i in self.followers]
        self.multiplier = np.array([hand.joints[i].multiplier for i in self.followers])
        self.offset = np.array([hand.joints[i].offset for i in self.followers])
        limits = np.array([j.force_limit for j in hand.joints], dtype=np.float64)
        limits[self.followers] = limits[self.leaders]  # a follower pushes like its leader
        self.force_limits = limits
        self.lower, self.upper = hand.limits[:, 0], hand.limits[:, 1]
        # The URDF's joint speed limits (getJointInfo field 11); <= 0 means none given.
        speeds = [float(client.call("getJointInfo", body, j)[11]) for j in self.joint_idx]
        self.max_speed = np.array([v if v > 0 else 10.0 for v in speeds])
        self._scale = 1.0
        self._pre = hand.posture(hand.open_amplitudes())
        self._closed = self._pre

    def preshape_q(self, grasp: Grasp, gripper: GripperSpec) -> Float:
        """The posture of the grasp's pre-shape amplitudes (the open hand without them)."""
        a = grasp.pregrasp_amplitudes
        return self.hand.posture(self.hand.open_amplitudes() if a is None else a)

    def open_fully(self) -> None:
        """Teleport the hand to its open pre-shape and command it (before settling)."""
        q = self.hand.posture(self.hand.open_amplitudes())
        self.teleport(q)
        self._pre = self._closed = q
        self._command(q)

    def set_force_limit(self, force_n: float) -> None:
        """Scale every motor's limit so the fingers press with ``force_n`` (the description's
        limits correspond to its ``max_force_n``)."""
        self._scale = float(force_n) / self.hand.max_force_n

    def command_preshape(self, grasp: Grasp, gripper: GripperSpec) -> None:
        """Command the grasp's pre-shape; remember the closed target of its closing."""
        hand = self.hand
        a = grasp.pregrasp_amplitudes
        pre_a = np.array(hand.open_amplitudes() if a is None else a, dtype=np.float64)
        self._pre = hand.posture(pre_a)
        pre_a[hand.close_eigengrasp] = hand.amplitude_range[hand.close_eigengrasp, 1]
        self._closed = hand.posture(pre_a)
        self._command(self._pre)

    def command_closing(self, s: float, close_time_s: float) -> None:
        """Command the posture a fraction ``s`` (0..1) of the way from pre-shape to closed
        (the backend ramps ``s`` over ``close_ramp_fraction`` of ``close_time_s``)."""
        s = min(max(s, 0.0), 1.0)
        self._command(self._pre + s * (self._closed - self._pre))

    def _command(self, q: Float) -> None:
        # One call per joint: the array form takes no speed limit.
        for i in self.actuated:
            self.client.call(
                "setJointMotorControl2",
                self.body,
                self.joint_idx[i],
                self.client.p.POSITION_CONTROL,
                targetPosition=float(q[i]),
                force=float(self.force_limits[i] * self._scale),
                maxVelocity=float(self.max_speed[i]),
            )
        self.drive_followers()

    def drive_followers(self) -> None:
        """Each follower toward ``offset + multiplier * q_leader`` of the leader's current
        angle, with the leader's force limit (PyBullet ignores ``<mimic>``)."""
        if not self.followers:
            return
        states = self.client.call(
            "getJointStates", self.body, [self.joint_idx[i] for i in self.leaders]
        )
        q_lead = np.array([s[0] for s in states], dtype=np.float64)
        target = self.offset + self.multiplier * q_lead
        f = self.followers
        target = np.clip(target, self.lower[f], self.upper[f])
        self.client.call(
            "setJointMotorControlArray",
            self.body,
            [self.joint_idx[i] for i in f],
            self.client.p.POSITION_CONTROL,
            targetPositions=target.tolist(),
            forces=(self.force_limits[f] * self._scale).tolist(),
        )


def make_hand_driver(
    client: PybulletClient,
    body: int,
    links: Mapping[str, int],
    joints: Mapping[str, int],
    hand: GripperSpec | None,
) -> PybulletPandaFingers | PybulletHandServos:
    """The driver of the mounted hand: the two-finger drive of a parallel jaw, else servos."""
    if is_parallel_jaw(hand):
        return PybulletPandaFingers(client, body, links, joints, hand)
    assert hand is not None
    return PybulletHandServos(client, body, links, joints, hand)


__all__ = [
    "FINGER_EFFORT_N",
    "PybulletHandServos",
    "PybulletPandaFingers",
    "make_hand_driver",
]
