"""Geometry of the Franka Hand (pybullet_data's panda.urdf), as a :class:`GripperSpec`.

The description (``hands/panda/hand.yaml``) names panda.urdf's hand links: the root
``panda_hand`` (bolted to ``panda_link8`` at -45 degrees about z), two prismatic finger
joints of 0..0.04 m each (the second mimics the first) and one eigengrasp, ``close``:
amplitude a closes each finger by a from fully open, so the pads are 2 (0.04 - a) apart.

Measured from the URDF and its collision meshes: the finger joints sit 0.0584 m in front of the
``panda_hand`` frame; each finger mesh spans x in [-0.0105, 0.0105], y in [0, 0.0264] (outward
from its inner face) and z in [0, 0.0538] from its joint, so fingertips end 0.1122 m in front
of the hand. The TCP is Franka's 0.1034 m in front of the flange, between the pads. The hand
body spans x in [-0.032, 0.032], y in [-0.104, 0.100], z in [-0.026, 0.066]. The closing
planner (``panda.py``) uses these as boxes.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from taskgrasp_core.hands import load_hand
from taskgrasp_core.types import Box, Grasp, GripperSpec

TCP_OFFSET_M = 0.1034
FINGER_BASE_Z_M = 0.0584
FINGER_TIP_Z_M = 0.1122
FINGER_MAX_M = 0.04
MAX_WIDTH_M = 2 * FINGER_MAX_M
FINGER_LINKS = ("panda_leftfinger", "panda_rightfinger")

# The palm box and one finger pad (+y finger at zero opening; its inner face at y = 0).
PALM_BOX = Box(center=(0.0, 0.0, 0.020 - TCP_OFFSET_M), half_extents=(0.032, 0.102, 0.046))
_Z0 = FINGER_BASE_Z_M - TCP_OFFSET_M
_Z1 = FINGER_TIP_Z_M - TCP_OFFSET_M
FINGER_PAD = Box(
    center=(0.0, 0.0132, 0.5 * (_Z0 + _Z1)), half_extents=(0.0105, 0.0132, 0.5 * (_Z1 - _Z0))
)


DESCRIPTION = Path(__file__).resolve().parent / "hands" / "panda" / "hand.yaml"


def panda_gripper_spec(max_force_n: float = 70.0) -> GripperSpec:
    """The Panda parallel jaw from its description; ``max_force_n`` is the continuous grip
    force (70 N per Franka), also the finger actuator's force limit."""
    spec = load_hand(DESCRIPTION)
    if max_force_n == spec.max_force_n:
        return spec
    joints = tuple(replace(j, force_limit=max_force_n) if j.actuated else j for j in spec.joints)
    return replace(spec, max_force_n=max_force_n, joints=joints)


def opening_m(joint_positions: Any) -> float:
    """Distance between the Panda's pads for a joint vector (q1, q2)."""
    return float(joint_positions[0] + joint_positions[1])


def joints_for_opening(opening: float) -> tuple[float, float]:
    """The joint vector (q1, q2) of an opening between the pads."""
    each = min(max(opening / 2.0, 0.0), FINGER_MAX_M)
    return each, each


def panda_grasp(
    T_world_gripper: Any,
    opening: float,
    contacts_world: Any,
    contact_normals_world: Any,
    finger_directions_world: Any,
    pregrasp_opening_m: float | None = None,
    contact_links: tuple[str, ...] = (),
    contact_fingers: tuple[str, ...] = (),
) -> Grasp:
    """A Panda grasp from its opening between the pads (m): the joint vector and the
    eigengrasp amplitude follow from the opening; ``contact_links`` and ``contact_fingers``
    name the link and finger of each contact."""
    q = np.array(joints_for_opening(opening))
    pre = None if pregrasp_opening_m is None else np.array(joints_for_opening(pregrasp_opening_m))
    return Grasp(
        T_world_gripper=T_world_gripper,
        amplitudes=np.array([FINGER_MAX_M - q[0]]),
        joint_positions=q,
        contacts_world=contacts_world,
        contact_normals_world=contact_normals_world,
        finger_directions_world=finger_directions_world,
        pregrasp_amplitudes=None if pre is None else np.array([FINGER_MAX_M - pre[0]]),
        pregrasp_joint_positions=pre,
        contact_links=contact_links,
        contact_fingers=contact_fingers,
    )
