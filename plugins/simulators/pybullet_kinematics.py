"""Panda arm kinematics in numpy, read from the URDF PyBullet loads, and a limit-aware IK.

The PyBullet backend solves IK here rather than with ``calculateInverseKinematics`` alone:
PyBullet's solver ignores the joint limits inside its iteration (the answer has to be clipped
afterwards, which leaves the hand off the target when a joint sits at its limit), and every
evaluation has to teleport the simulated arm. This chain is the URDF's own joint origins and
axes, so its forward kinematics match ``getLinkState`` of the link frame to rounding; the IK is
damped least squares (Levenberg-Marquardt damping) that locks a joint at its limit and solves
with the others, plus restarts from other configurations.

Nothing here imports pybullet.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import SimulationError
from taskgrasp_plugins.simulators.execution import IKResult

Float = NDArray[np.float64]


def _rpy_matrix(r: float, p: float, y: float) -> Float:
    """URDF fixed-axis roll-pitch-yaw: ``Rz(y) @ Ry(p) @ Rx(r)``."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _axis_angle(axis: Float, angle: float) -> Float:
    """Rotation matrix about a unit axis (Rodrigues; the Panda's joints all turn about z)."""
    x, y, z = axis
    if x == 0.0 and y == 0.0 and z == 1.0:
        c, s = math.cos(angle), math.sin(angle)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def rotvec(R: Float) -> Float:
    """Axis-angle vector of a rotation matrix (rad), stable near 0 and near pi."""
    c = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return 0.5 * w
    if angle > math.pi - 1e-4:
        # sin(angle) ~ 0: take the axis from the symmetric part, sign from w.
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / math.sqrt(max(B[k, k], 1e-12))
        if float(axis @ w) < 0:
            axis = -axis
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * math.sin(angle)) * w


def pose_error(T: Float, T_target: Float) -> tuple[Float, float, float]:
    """6-vector error (world frame: position, rotation vector) and its two norms."""
    e = np.concatenate([T_target[:3, 3] - T[:3, 3], rotvec(T_target[:3, :3] @ T[:3, :3].T)])
    return e, float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))


class PandaChain:
    """Serial chain from the URDF root link to ``tip_link`` through the named revolute joints.

    ``T_world_base`` places the root link frame in the world (the backend measures it once
    from PyBullet after loading, so any base offset is included exactly).
    """

    def __init__(self, urdf: Path, joints: Sequence[str], tip_link: str) -> None:
        root = ET.parse(urdf).getroot()
        by_child: dict[str, ET.Element] = {}
        for j in root.iter("joint"):
            child = j.find("child")
            if child is not None:
                by_child[child.attrib["link"]] = j
        chain: list[ET.Element] = []
        link = tip_link
        while link in by_child:
            j = by_child[link]
            chain.append(j)
            parent = j.find("parent")
            assert parent is not None
            link = parent.attrib["link"]
        chain.reverse()
        # Fold fixed joints into the next origin; keep (origin, axis) per revolute joint.
        self._origins: list[Float] = []
        self._axes: list[Float] = []
        names: list[str] = []
        pending = np.eye(4)
        for j in chain:
            T = np.eye(4)
            o = j.find("origin")
            if o is not None:
                xyz = [float(v) for v in o.attrib.get("xyz", "0 0 0").split()]
                rpy = [float(v) for v in o.attrib.get("rpy", "0 0 0").split()]
                T[:3, :3] = _rpy_matrix(*rpy)
                T[:3, 3] = xyz
            pending = pending @ T
            if j.attrib["type"] == "fixed":
                continue
            if j.attrib["type"] not in ("revolute", "continuous"):
                raise SimulationError(f"{urdf}: joint {j.attrib['name']} is not revolute")
            a = j.find("axis")
            axis = np.array(
                [float(v) for v in (a.attrib["xyz"] if a is not None else "1 0 0").split()]
            )
            self._origins.append(pending)
            self._axes.append(axis / np.linalg.norm(axis))
            names.append(j.attrib["name"])
            pending = np.eye(4)
        self._tip = pending
        if tuple(names) != tuple(joints):
            raise SimulationError(f"{urdf}: chain to {tip_link} has joints {names}, not {joints}")
        self.T_world_base = np.eye(4)

    @property
    def dof(self) -> int:
        return len(self._axes)

    def fk(self, q: Iterable[float]) -> Float:
        """World pose of the tip link frame."""
        T = self.T_world_base
        for T_joint, a, v in zip(self._origins, self._axes, q, strict=True):
            T = T @ T_joint
            T[:3, :3] = T[:3, :3] @ _axis_angle(a, float(v))
        return T @ self._tip

    def fk_jacobian(self, q: Iterable[float]) -> tuple[Float, Float]:
        """Tip pose and the 6 x n geometric Jacobian (world linear; world angular)."""
        T = self.T_world_base
        origins, axes = [], []
        for T_joint, a, v in zip(self._origins, self._axes, q, strict=True):
            T = T @ T_joint
            origins.append(T[:3, 3].copy())
            axes.append(T[:3, :3] @ a)
            T[:3, :3] = T[:3, :3] @ _axis_angle(a, float(v))
        T = T @ self._tip
        Z = np.array(axes).T
        P = T[:3, 3][:, None] - np.array(origins).T
        return T, np.vstack([np.cross(Z.T, P.T).T, Z])


def solve_dls(
    chain: PandaChain,
    T_target: Float,
    q0: Float,
    lower: Float,
    upper: Float,
    *,
    damping: float = 0.05,
    iters: int = 150,
    stop_m: float = 1e-5,
    stop_rad: float = 1e-4,
    max_step_rad: float = 0.3,
) -> IKResult:
    """Damped least squares from ``q0`` with joint limits handled as an active set.

    Each iteration solves ``(J Jᵀ + λ² I) y = e`` for the free joints; a joint the step would
    push through its limit is locked at the limit and the step is re-solved with the others, so
    the remaining joints make up for it (clipping after the step would leave the error). The
    damping adapts (Levenberg-Marquardt): halved after a step that lowered the error, tripled
    and the step retried after one that did not. Rotation errors count 0.1 m per rad, so the
    5 mm / 3 deg tolerances weigh about the same. Stops within ``stop_m``/``stop_rad``, after
    ``iters`` iterations, or when the error has stopped shrinking for 8 iterations.
    """
    w = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])  # m per m, m per rad
    n = chain.dof
    q = np.clip(np.asarray(q0, dtype=np.float64), lower, upper)
    T, J = chain.fk_jacobian(q)
    e, ep, er = pose_error(T, T_target)
    cost = float(np.sum((w * e) ** 2))
    lam = damping
    stall = 0
    for _ in range(iters):
        if ep <= stop_m and er <= stop_rad:
            break
        Jw = w[:, None] * J
        ew = w * e
        free = np.ones(n, dtype=bool)
        dq = np.zeros(n)
        for _pass in range(n):
            Jf = Jw[:, free]
            y = np.linalg.solve(Jf @ Jf.T + lam**2 * np.eye(6), ew)
            dq = np.zeros(n)
            dq[free] = Jf.T @ y
            big = float(np.max(np.abs(dq)))
            if big > max_step_rad:
                dq *= max_step_rad / big
            out = free & (((q + dq) < lower) | ((q + dq) > upper))
            if not out.any():
                break
            free &= ~out
            if not free.any():
                break
        q_new = np.clip(q + dq, lower, upper)
        T_new, J_new = chain.fk_jacobian(q_new)
        e_new, ep_new, er_new = pose_error(T_new, T_target)
        cost_new = float(np.sum((w * e_new) ** 2))
        if cost_new < cost:
            stall = 0 if cost_new < 0.999 * cost else stall + 1
            q, J, e, ep, er, cost = q_new, J_new, e_new, ep_new, er_new, cost_new
            lam = max(lam * 0.5, 1e-4)
        else:
            stall += 1
            lam = min(lam * 3.0, 10.0)
        if stall >= 8:
            break
    return IKResult(q, ep, er)
