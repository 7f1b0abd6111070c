"""Geometry of the Franka Hand (pybullet_data's panda.urdf), as a :class:`GripperSpec`.

Measured from the URDF and its collision meshes: the finger joints sit 0.0584 m in front of the
``panda_hand`` frame; each finger mesh spans x in [-0.0105, 0.0105], y in [0, 0.0264] (outward
from its inner face) and z in [0, 0.0538] from its joint, so fingertips end 0.1122 m in front
of the hand. The TCP is Franka's 0.1034 m in front of the flange, between the pads. The hand
body spans x in [-0.032, 0.032], y in [-0.104, 0.100], z in [-0.026, 0.066].
"""

from __future__ import annotations

import numpy as np

from taskgrasp_core.geometry import make_pose
from taskgrasp_core.types import Box, GripperSpec

TCP_OFFSET_M = 0.1034
FINGER_BASE_Z_M = 0.0584
FINGER_TIP_Z_M = 0.1122


def panda_gripper_spec(max_force_n: float = 70.0) -> GripperSpec:
    """The Panda parallel jaw; ``max_force_n`` is the continuous grip force (70 N per Franka)."""
    z0 = FINGER_BASE_Z_M - TCP_OFFSET_M
    z1 = FINGER_TIP_Z_M - TCP_OFFSET_M
    return GripperSpec(
        name="panda",
        T_hand_tcp=make_pose(t=(0.0, 0.0, TCP_OFFSET_M)),
        max_width_m=0.08,
        min_width_m=0.0,
        palm_boxes_tcp=(
            Box(center=(0.0, 0.0, 0.020 - TCP_OFFSET_M), half_extents=(0.032, 0.102, 0.046)),
        ),
        finger_pad=Box(
            center=(0.0, 0.0132, 0.5 * (z0 + z1)),
            half_extents=(0.0105, 0.0132, 0.5 * (z1 - z0)),
        ),
        eigengrasps=np.array([[1.0, 1.0]]),
        max_force_n=max_force_n,
    )
