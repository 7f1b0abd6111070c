"""Geometry of the Franka Hand (pybullet_data's panda.urdf), as a :class:`GripperSpec`.

The description (``hands/panda/hand.yaml`` once shipped; until then the same mapping here)
names panda.urdf's hand links: the root ``panda_hand`` (bolted to ``panda_link8`` at -45
degrees about z), two prismatic finger joints of 0..0.04 m each (the second mimics the first)
and one eigengrasp, ``close``: amplitude a closes each finger by a from fully open, so the
opening between the pads is 2 (0.04 - a).

Measured from the URDF and its collision meshes: the finger joints sit 0.0584 m in front of the
``panda_hand`` frame; each finger mesh spans x in [-0.0105, 0.0105], y in [0, 0.0264] (outward
from its inner face) and z in [0, 0.0538] from its joint, so fingertips end 0.1122 m in front
of the hand. The TCP is Franka's 0.1034 m in front of the flange, between the pads. The hand
body spans x in [-0.032, 0.032], y in [-0.104, 0.100], z in [-0.026, 0.066]. The closing
planner (``panda.py``) uses these as boxes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from taskgrasp_core.hands import spec_from_description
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


def panda_description(max_force_n: float = 70.0) -> dict[str, Any]:
    """The Franka Hand's description mapping (the format of docs/hands.md)."""
    return {
        "format": "taskgrasp-hand",
        "version": 1,
        "name": "panda",
        "urdf_package": "pybullet_data",
        "urdf": "franka_panda/panda.urdf",
        "root_link": "panda_hand",
        "mount": {"xyz": [0, 0, 0], "rpy": [0, 0, -math.pi / 4]},
        "tcp": {"xyz": [0, 0, TCP_OFFSET_M], "rpy": [0, 0, 0]},
        "joints": [
            {"name": "panda_finger_joint1", "actuated": True},
            {
                "name": "panda_finger_joint2",
                "actuated": False,
                "mimic": {"joint": "panda_finger_joint1", "multiplier": 1.0, "offset": 0.0},
            },
        ],
        # Franka: 70 N continuous grip force; the position gain makes a 1 mm error ask 3 N.
        "actuators": {"panda_finger_joint1": {"kp": 3000.0, "force_limit": max_force_n}},
        "eigengrasps": {
            "names": ["close"],
            "origin": [FINGER_MAX_M, FINGER_MAX_M],
            "basis": [[-1.0, -1.0]],
            "amplitude_range": [[0.0, FINGER_MAX_M]],
            "close": "close",
        },
        "fingers": [
            {
                "name": "left",
                "joints": ["panda_finger_joint1"],
                "links": ["panda_leftfinger"],
                "contact_links": ["panda_leftfinger"],
            },
            {
                "name": "right",
                "joints": ["panda_finger_joint2"],
                "links": ["panda_rightfinger"],
                "contact_links": ["panda_rightfinger"],
            },
        ],
        "palm_links": ["panda_hand"],
        "max_force_n": max_force_n,
        "source": "pybullet_data franka_panda/panda.urdf; Franka Hand data sheet (70 N)",
    }


def panda_gripper_spec(max_force_n: float = 70.0) -> GripperSpec:
    """The Panda parallel jaw; ``max_force_n`` is the continuous grip force (70 N per Franka)."""
    return spec_from_description(panda_description(max_force_n), Path(__file__))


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
) -> Grasp:
    """A Panda grasp from its opening between the pads (m): the joint vector and the
    eigengrasp amplitude follow from the opening."""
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
    )
