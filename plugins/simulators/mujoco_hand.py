"""The Panda hand in MuJoCo: the one place of the MuJoCo backend that knows its two fingers.

Model side, :func:`add_panda_fingers` (mimic equality, the width tendon and its force-limited
position actuator, the servo's damping on the finger joints) with :data:`FINGER_BODIES` and
:data:`FINGER_TENDON`; run side, :class:`MujocoPandaFingers` (addresses, width command, force
limit, finger-object contacts).
A hand mounted from a description (URDF, joints, eigengrasps, TCP, mount pose) replaces this
module; the scene builder and the backend call only what is here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert, transform_points
from taskgrasp_core.types import Grasp, GripperSpec
from taskgrasp_plugins.simulators.common import FINGER_JOINTS, FINGER_MAX_M

Float = NDArray[np.float64]

FINGER_BODIES: tuple[str, str] = ("panda_leftfinger", "panda_rightfinger")
FINGER_TENDON = "finger_width"
FINGER_ACTUATOR = "act_fingers"
# How far the fingertips hang below ``panda_hand`` (m, pointing down): the transit clears the
# object's top by this plus ``transit_clearance_m``.
FINGERTIP_REACH_M = 0.112
MAX_WIDTH_M = 2 * FINGER_MAX_M
# Force-controlled grasp (the Franka Hand's grasp()): the closing drives the width servo's
# target this many times (grip force / kp) past fully closed, so once the pads touch the
# servo saturates at the grip force whatever the width, down to zero (1 would be exactly
# the grip force at zero width; 1.5 keeps it saturated through the servo's damping).
SQUEEZE_FACTOR = 1.5


def squeeze_m(grip_force_n: float, kp_n_m: float) -> float:
    """How far past fully closed (m) the force-controlled closing drives the width target:
    ``SQUEEZE_FACTOR * grip_force_n / kp_n_m`` (21 mm for 70 N at 5,000 N/m)."""
    return SQUEEZE_FACTOR * grip_force_n / kp_n_m


def add_panda_fingers(
    spec: Any, mujoco: Any, *, kp_n_m: float, kv_n_s_m: float, grip_force_n: float
) -> None:
    """The Panda hand's fingers in an MjSpec: mimic coupling, width tendon, its actuator.

    The URDF's mimic joint: finger 2 follows finger 1. One position actuator drives the
    opening width q1 + q2 through a fixed tendon, so its force (clamped to the grip force)
    is the force each pad presses with. Its target may go :func:`squeeze_m` below zero: the
    grasp is force-controlled, as the Franka Hand's (see :class:`MujocoPandaFingers`).

    The servo's damping ``kv_n_s_m`` (on the width) is passive damping on the two finger
    joints, not the actuator's ``kv``. With the mimic
    holding ``q1 = q2``, a width damping ``kv`` exerts ``-kv (v1 + v2) = -2 kv v`` on each
    joint, so each joint gets ``2 kv`` on top of its own 2 N s/m.

    Why: the actuator's ``kv`` acts through the width tendon, which spans two sibling joints,
    and MuJoCo 4.2's implicit integrators no longer take that tendon's velocity derivative
    (4.1 did): the ``kv`` was integrated explicitly, at ``kv dt / m`` far above 2 for a
    finger's few grams, so the servo's force flipped between its limits every step and the
    fingers chattered at 66.5 mm when commanded to 80 mm (a tendon damping instead of the
    actuator's ``kv`` diverges outright). A saturated actuator's ``kv`` is dropped from the
    derivative in both versions (its clamped force does not depend on velocity). Joint
    damping is integrated implicitly in every case, and at rest the servo presses with the
    same clamped force.
    ``test_saturated_finger_servo_settles_without_chatter`` checks it.
    """
    for name in FINGER_JOINTS:
        joint = spec.joint(name)
        joint.armature = 0.01
        joint.damping = [2.0 + 2.0 * kv_n_s_m, 0.0, 0.0]
        # The URDF's 20 N finger effort would cap the grip below GripperSpec.max_force_n;
        # the tendon actuator's force range is the grip limit instead.
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    follower, leader = FINGER_JOINTS[1], FINGER_JOINTS[0]
    mimic_equality(spec, mujoco, follower, leader, offset=0.0, multiplier=1.0)
    tendon = spec.add_tendon(name=FINGER_TENDON)
    for name in FINGER_JOINTS:
        tendon.wrap_joint(name, 1.0)
    act = spec.add_actuator(name=FINGER_ACTUATOR, target=FINGER_TENDON)
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON
    act.set_to_position(kp=kp_n_m, kv=0.0)  # the damping is on the joints, above
    act.ctrlrange = [-squeeze_m(grip_force_n, kp_n_m), MAX_WIDTH_M]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-grip_force_n, grip_force_n]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def mimic_equality(
    spec: Any, mujoco: Any, follower: str, leader: str, *, offset: float, multiplier: float
) -> Any:
    """The joint equality ``q_follower = offset + multiplier * q_leader`` (a URDF mimic), stiff
    (``solref`` 5 ms): the one MuJoCo's URDF importer made from the ``<mimic>`` tag when there
    is one (MuJoCo 4 imports mimics), else a new one. Stacking a second equality on the
    same pair would make the constraint rank-deficient for nothing."""
    eq = next(
        (
            e
            for e in spec.equalities
            if e.type == mujoco.mjtEq.mjEQ_JOINT and (e.name1, e.name2) == (follower, leader)
        ),
        None,
    )
    if eq is None:
        eq = spec.add_equality(name=f"mimic_{follower}")
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.name1, eq.name2 = follower, leader
    elif not eq.name:
        eq.name = f"mimic_{follower}"
    data = np.zeros(len(eq.data))
    data[0], data[1] = offset, multiplier  # polycoef: q1 = a0 + a1 q2
    eq.data = data
    eq.solref = [0.005, 1.0]
    return eq


class MujocoPandaFingers:
    """The fingers of one compiled model: width command and reading, force limit, contacts.

    Two commands, as the Franka Hand's ``move()`` and ``grasp()``: :meth:`command_width` is a
    position command (the 5,000 N/m servo reaches a width, pushing with at most the grip
    force); :meth:`command_closing` is the force-controlled grasp. Its target runs from the
    pre-shape past fully closed to :func:`squeeze_m` below zero, so once the pads meet the
    object the servo is saturated and each pad presses with the grip force at any width. A
    width target of 0 would press a 3 mm wall with 5,000 x 0.003 = 15 N only (docs/objects.md,
    "Hard shapes"); the real hand applies its set force (up to 70 N continuous) at any width.
    """

    def __init__(self, model: Any) -> None:
        self.qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in FINGER_JOINTS])
        self.act = model.actuator(FINGER_ACTUATOR).id
        self._kp_n_m = float(model.actuator_gainprm[self.act, 0])
        self._squeeze_m = squeeze_m(float(model.actuator_forcerange[self.act, 1]), self._kp_n_m)
        self.geoms: list[set[int]] = [
            set(np.flatnonzero(model.geom_bodyid == model.body(b).id).tolist())
            for b in FINGER_BODIES
        ]
        self._open_w = MAX_WIDTH_M

    def open_fully(self, data: Any) -> None:
        """Teleport the fingers fully open and command that opening (before settling)."""
        data.qpos[self.qadr] = FINGER_MAX_M
        data.ctrl[self.act] = MAX_WIDTH_M

    def set_force_limit(self, model: Any, force_n: float) -> None:
        """Clamp the width actuator (the force each pad presses with) to ``force_n``; the
        closing's target goes far enough past closed to press with it."""
        model.actuator_forcerange[self.act] = (-force_n, force_n)
        self._squeeze_m = squeeze_m(force_n, self._kp_n_m)
        model.actuator_ctrlrange[self.act, 0] = -self._squeeze_m

    def command_preshape(self, data: Any, grasp: Grasp) -> None:
        """Open to the grasp's pre-shape (the sum of its two finger joints)."""
        q = grasp.pregrasp_joint_positions
        self._open_w = MAX_WIDTH_M if q is None else float(np.clip(q[0] + q[1], 0, MAX_WIDTH_M))
        self.command_width(data, self._open_w)

    def command_closing(self, data: Any, s: float) -> None:
        """The force-controlled grasp, a fraction ``s`` (0..1) of the way: the width target
        runs from the pre-shape to :func:`squeeze_m` below closed (at ``s = 1`` each pad
        presses with the grip force at any width)."""
        s = min(max(s, 0.0), 1.0)
        data.ctrl[self.act] = self._open_w - s * (self._open_w + self._squeeze_m)

    def command_width(self, data: Any, width_m: float) -> None:
        """Target opening between the pads (m), clamped to the hand's range."""
        data.ctrl[self.act] = float(np.clip(width_m, 0.0, MAX_WIDTH_M))

    def width_m(self, data: Any) -> float:
        """Current opening between the pads (sum of the two finger joints), m."""
        return float(np.sum(data.qpos[self.qadr]))

    def contacts(
        self, data: Any, obj_geoms: set[int], T_world_obj: Float
    ) -> tuple[Float, tuple[bool, ...]]:
        """Finger-object contact points in the object frame, and which fingers touch."""
        return _finger_object_contacts(data, self.geoms, obj_geoms, T_world_obj)


# --------------------------------------------------------------------------------------------
# Any hand from its description
# --------------------------------------------------------------------------------------------


def is_parallel_jaw(hand: GripperSpec | None) -> bool:
    """A two-finger hand with one eigengrasp driving two prismatic joints, the second a
    mirror follower of the first (the Franka Hand): driven through a width tendon, whose
    force is the force each pad presses with."""
    if hand is None:
        return True
    kinds = {j.name: j.kind for j in hand.kinematic_joints}
    js = hand.joints
    return (
        len(hand.eigengrasp_names) == 1
        and len(js) == 2
        and all(kinds.get(j.name) == "prismatic" for j in js)
        and js[1].mimic == js[0].name
        and js[1].multiplier == 1.0
        and js[1].offset == 0.0
    )


def finger_bodies(hand: GripperSpec | None) -> tuple[str, ...]:
    """Bodies whose geoms are fingers (contact pairs with the object, finger friction)."""
    if hand is None:
        return FINGER_BODIES
    return tuple(dict.fromkeys(link for f in hand.fingers for link in f.links))


def hand_bodies(hand: GripperSpec | None) -> tuple[str, ...]:
    """Every body of the hand (gravity-compensated with the arm)."""
    if hand is None:
        return ("panda_hand", "panda_grasptarget", *FINGER_BODIES)
    return (hand.root_link, *dict.fromkeys(j.child for j in hand.kinematic_joints))


def add_hand_servos(spec: Any, mujoco: Any, hand: GripperSpec) -> None:
    """A described hand's joints in an MjSpec: a position servo (kp, kv from the description,
    force range its force limit) on every actuated joint, and a joint equality for every
    follower (``q = offset + multiplier * q_leader``)."""
    for j in hand.joints:
        joint = spec.joint(j.name)
        joint.armature = 0.005
        joint.damping = [0.05, 0.0, 0.0]
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if j.mimic is not None:
            mimic_equality(spec, mujoco, j.name, j.mimic, offset=j.offset, multiplier=j.multiplier)
            continue
        act = spec.add_actuator(name=f"act_{j.name}", target=j.name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=j.kp, kv=max(j.kv, 0.0))
        act.ctrlrange = [j.lower, j.upper]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-j.force_limit, j.force_limit]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


class MujocoHandServos:
    """A described hand in one compiled model: postures commanded to its servos, force
    limits, contacts per finger.

    Closing drives the closing eigengrasp from the grasp's pre-shape to the end of its range
    (the other eigengrasps held), so each servo saturates at its force limit on the object.
    """

    def __init__(self, model: Any, hand: GripperSpec) -> None:
        self.hand = hand
        self.qadr = np.array([model.jnt_qposadr[model.joint(j.name).id] for j in hand.joints])
        self.actuated = [i for i, j in enumerate(hand.joints) if j.mimic is None]
        self.act = np.array(
            [model.actuator(f"act_{hand.joints[i].name}").id for i in self.actuated]
        )
        self.limits = np.array([hand.joints[i].force_limit for i in self.actuated])
        self.geoms: list[set[int]] = []
        for f in hand.fingers:
            ids: set[int] = set()
            for link in f.links:
                ids |= set(np.flatnonzero(model.geom_bodyid == model.body(link).id).tolist())
            self.geoms.append(ids)
        self._pre = hand.posture(hand.open_amplitudes())
        self._closed = self._pre

    def open_fully(self, data: Any) -> None:
        """Teleport the hand to its open pre-shape and command it (before settling)."""
        q = self.hand.posture(self.hand.open_amplitudes())
        data.qpos[self.qadr] = q
        data.ctrl[self.act] = q[self.actuated]

    def set_force_limit(self, model: Any, force_n: float) -> None:
        """Scale every servo's limit so the fingers press with ``force_n`` (the description's
        limits correspond to its ``max_force_n``)."""
        scale = force_n / self.hand.max_force_n
        model.actuator_forcerange[self.act] = np.c_[-self.limits * scale, self.limits * scale]

    def command_preshape(self, data: Any, grasp: Grasp) -> None:
        """Command the grasp's pre-shape; remember the closed target of its closing."""
        hand = self.hand
        pre_a = grasp.pregrasp_amplitudes
        if pre_a is None:
            pre_a = hand.open_amplitudes()
        self._pre = hand.posture(pre_a)
        closed_a = np.array(pre_a, dtype=np.float64)
        closed_a[hand.close_eigengrasp] = hand.amplitude_range[hand.close_eigengrasp, 1]
        self._closed = hand.posture(closed_a)
        data.ctrl[self.act] = self._pre[self.actuated]

    def command_closing(self, data: Any, s: float) -> None:
        """Command the posture a fraction ``s`` (0..1) of the way from pre-shape to closed."""
        q = self._pre + min(max(s, 0.0), 1.0) * (self._closed - self._pre)
        data.ctrl[self.act] = q[self.actuated]

    def contacts(
        self, data: Any, obj_geoms: set[int], T_world_obj: Float
    ) -> tuple[Float, tuple[bool, ...]]:
        """Finger-object contact points in the object frame, and which fingers touch."""
        return _finger_object_contacts(data, self.geoms, obj_geoms, T_world_obj)


def _finger_object_contacts(
    data: Any, finger_geoms: list[set[int]], obj_geoms: set[int], T_world_obj: Float
) -> tuple[Float, tuple[bool, ...]]:
    n = data.ncon
    g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
    pts = []
    touching = [False] * len(finger_geoms)
    for k in range(n):
        a, b = int(g1[k]), int(g2[k])
        for f, fingers in enumerate(finger_geoms):
            if (a in fingers and b in obj_geoms) or (b in fingers and a in obj_geoms):
                touching[f] = True
                pts.append(np.array(data.contact.pos[k]))
    out = transform_points(invert(T_world_obj), np.array(pts)) if pts else np.zeros((0, 3))
    return out, tuple(touching)


def make_hand_driver(model: Any, hand: GripperSpec | None) -> MujocoPandaFingers | MujocoHandServos:
    """The driver of the mounted hand: the width tendon of a parallel jaw, else servos."""
    if is_parallel_jaw(hand):
        return MujocoPandaFingers(model)
    assert hand is not None
    return MujocoHandServos(model, hand)
