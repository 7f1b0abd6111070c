"""The Franka Panda as both backends load it (pybullet_data's URDF), and headless rendering.

The engine-agnostic protocol is in :mod:`~taskgrasp_plugins.simulators.execution` (waypoints,
phases, settings, IK restarts, verdict), the table and tray in
:mod:`~taskgrasp_plugins.simulators.scene`, the render-noise loop in
:mod:`~taskgrasp_plugins.simulators.rendering`. This module holds what is the *robot's*:
the arm's joint names, limits and home pose, and the Panda hand's finger joints and range
(the hand-specific constants both engines share; see ``docs/architecture.md``, "Where the
Panda hand is written", for every place a hand description will replace).
"""

from __future__ import annotations

import os
from pathlib import Path

from taskgrasp_core.errors import SimulationError

ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
HAND_LINK = "panda_hand"
# A comfortable configuration with the hand above the tray, pointing down, fingers along y.
HOME_Q: tuple[float, ...] = (0.0, -0.5, 0.0, -2.3, 0.0, 1.8, 0.785)
# Joint limits of pybullet_data's panda.urdf (rad).
ARM_LOWER: tuple[float, ...] = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
ARM_UPPER: tuple[float, ...] = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)

# The Panda hand (two prismatic fingers, mimic-coupled in the URDF). Every engine-specific use
# of these sits in one place per engine: ``mujoco_hand`` and the hand section of
# ``pybullet_robot.PybulletPanda``.
FINGER_JOINTS: tuple[str, str] = ("panda_finger_joint1", "panda_finger_joint2")
FINGER_MAX_M = 0.04  # each finger; 0.08 m opening


def panda_urdf_path() -> Path:
    """Path of the Franka Panda URDF shipped by pybullet_data (Apache-2.0)."""
    import pybullet_data

    path = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    if not path.is_file():
        raise SimulationError(f"pybullet_data has no Panda model at {path}; reinstall pybullet")
    return path


def headless_gl() -> None:
    """Default MuJoCo to EGL off-screen rendering unless the user chose a backend."""
    os.environ.setdefault("MUJOCO_GL", "egl")
