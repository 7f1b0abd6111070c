"""The Panda hand in MuJoCo: the one place of the MuJoCo backend that knows its two fingers.

Model side, :func:`add_panda_fingers` (mimic equality, the width tendon and its force-limited
position actuator) with :data:`FINGER_BODIES` and :data:`FINGER_TENDON`; run side,
:class:`MujocoPandaFingers` (addresses, width command, force limit, finger-object contacts).
A hand mounted from a description (URDF, joints, eigengrasps, TCP, mount pose) replaces this
module; the scene builder and the backend call only what is here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert, transform_points
from taskgrasp_plugins.simulators.common import FINGER_JOINTS, FINGER_MAX_M

Float = NDArray[np.float64]

FINGER_BODIES: tuple[str, str] = ("panda_leftfinger", "panda_rightfinger")
FINGER_TENDON = "finger_width"
FINGER_ACTUATOR = "act_fingers"
# How far the fingertips hang below ``panda_hand`` (m, pointing down): the transit clears the
# object's top by this plus ``transit_clearance_m``.
FINGERTIP_REACH_M = 0.112
MAX_WIDTH_M = 2 * FINGER_MAX_M


def add_panda_fingers(
    spec: Any, mujoco: Any, *, kp_n_m: float, kv_n_s_m: float, grip_force_n: float
) -> None:
    """The Panda hand's fingers in an MjSpec: mimic coupling, width tendon, its actuator.

    The URDF's mimic joint: finger 2 follows finger 1. One position actuator drives the
    opening width q1 + q2 through a fixed tendon, so its force (clamped to the grip force)
    is the force each pad presses with.
    """
    for name in FINGER_JOINTS:
        joint = spec.joint(name)
        joint.armature = 0.01
        joint.damping = [2.0, 0.0, 0.0]
        # The URDF's 20 N finger effort would cap the grip below GripperSpec.max_force_n;
        # the tendon actuator's force range is the grip limit instead.
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    eq = spec.add_equality(name="finger_mimic")
    eq.type = mujoco.mjtEq.mjEQ_JOINT
    eq.name1, eq.name2 = FINGER_JOINTS
    data = np.zeros(len(eq.data))
    data[1] = 1.0  # polycoef: q1 = 0 + 1 * q2
    eq.data = data
    eq.solref = [0.005, 1.0]
    tendon = spec.add_tendon(name=FINGER_TENDON)
    for name in FINGER_JOINTS:
        tendon.wrap_joint(name, 1.0)
    act = spec.add_actuator(name=FINGER_ACTUATOR, target=FINGER_TENDON)
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON
    act.set_to_position(kp=kp_n_m, kv=kv_n_s_m)
    act.ctrlrange = [0.0, MAX_WIDTH_M]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-grip_force_n, grip_force_n]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


class MujocoPandaFingers:
    """The fingers of one compiled model: width command and reading, force limit, contacts."""

    def __init__(self, model: Any) -> None:
        self.qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in FINGER_JOINTS])
        self.act = model.actuator(FINGER_ACTUATOR).id
        self.geoms: list[set[int]] = [
            set(np.flatnonzero(model.geom_bodyid == model.body(b).id).tolist())
            for b in FINGER_BODIES
        ]

    def open_fully(self, data: Any) -> None:
        """Teleport the fingers fully open and command that opening (before settling)."""
        data.qpos[self.qadr] = FINGER_MAX_M
        data.ctrl[self.act] = MAX_WIDTH_M

    def set_force_limit(self, model: Any, force_n: float) -> None:
        """Clamp the width actuator (the force each pad presses with) to ``force_n``."""
        model.actuator_forcerange[self.act] = (-force_n, force_n)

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
        n = data.ncon
        g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
        pts = []
        touching = [False] * len(self.geoms)
        for k in range(n):
            a, b = int(g1[k]), int(g2[k])
            for f, fingers in enumerate(self.geoms):
                if (a in fingers and b in obj_geoms) or (b in fingers and a in obj_geoms):
                    touching[f] = True
                    pts.append(np.array(data.contact.pos[k]))
        out = transform_points(invert(T_world_obj), np.array(pts)) if pts else np.zeros((0, 3))
        return out, tuple(touching)
