"""The execution protocol, engine-agnostic: waypoints, phases, settings, IK restarts, verdict.

Both backends (MuJoCo and PyBullet) run the same protocol of Section IV: from the planned
grasp, a pre-grasp ``pregrasp_offset_m`` back along the approach axis, the straight approach,
a force-limited close, a lift of ``lift_height_m`` along world z, a hold of ``hold_time_s``,
and the verdict "stable" when the object is still between the fingers and raised at least
``success_min_raise_m``. What is written here is the same in both engines; each backend keeps
only its engine's calls (stepping, contacts, a single IK solve, rendering).

Nothing here imports a physics engine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError, SimulationError
from taskgrasp_core.geometry import invert, make_pose
from taskgrasp_core.hands import hand_hull_vertices_world
from taskgrasp_core.sensor import DepthNoiseModel
from taskgrasp_core.types import ExecutionProtocol, Grasp, GripperSpec, SceneLayout

Float = NDArray[np.float64]

# The phases of one execution, in order; ``ExecutionResult.phase_times_s`` uses these keys.
PHASES: tuple[str, ...] = ("pregrasp", "approach", "close", "lift", "hold")

# ---------------------------------------------------------------------------------------------
# Divergence: when the simulated state is no longer physical (both engines)
# ---------------------------------------------------------------------------------------------

# An object centre of mass this far below the table top has gone through the support or
# fallen off the table: it has left the scene.
LEFT_SCENE_DROP_M = 0.05
# Objects farther than this from the world origin, or faster than this, have left the
# simulation (an exploding contact throws them); checked on the object's free body.
DIVERGED_DISTANCE_M = 5.0
DIVERGED_SPEED_M_S = 50.0
# A generalised velocity (rad/s or m/s) above this is a blown-up state, not motion.
DIVERGED_QVEL = 1e3
# How often the state checks run while stepping: 50 ms of simulated time catches a falling
# object within ~1.5 cm of free fall past LEFT_SCENE_DROP_M, at < 1 % of the stepping cost.
CHECK_EVERY_S = 0.05


def left_scene_reason(com_z_m: float, layout: SceneLayout, t_s: float) -> str:
    """Why the object has left the scene (its centre of mass fell ``LEFT_SCENE_DROP_M`` below
    the table top, or is not finite), or "" while it has not. Same message in every engine."""
    floor_m = layout.table_top_z_m - LEFT_SCENE_DROP_M
    if math.isfinite(com_z_m) and com_z_m > floor_m:
        return ""
    return (
        f"object left the scene: its centre of mass is at z = {com_z_m:.3f} m, more than "
        f"{LEFT_SCENE_DROP_M:.2f} m below the table top, at t = {t_s:.3f} s"
    )


def settle_failure(why: str) -> SimulationError:
    """The error ``reset`` raises when the scene diverged while the object settled (the same
    message in every engine, e.g. ``... settling: object left the scene: ...``)."""
    return SimulationError(f"the scene diverged while settling: {why}")


def runaway_reason(position_m: Sequence[float], speed_m_s: float) -> str:
    """Why an object position/speed is no longer physical, or ""."""
    dist = float(np.linalg.norm(np.asarray(position_m, dtype=np.float64)))
    if dist > DIVERGED_DISTANCE_M:
        return f"object flew to {dist:.1f} m from the origin"
    if speed_m_s > DIVERGED_SPEED_M_S:
        return f"object speed {speed_m_s:.0f} m/s"
    return ""


# ---------------------------------------------------------------------------------------------
# Settings shared by both backends, checked once
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CommonSettings:
    """The ``sim`` keys both backends take, checked (each is a key of ``conf/sim/*.yaml``).

    Angles are stored in radians (``ik_tolerance_deg`` arrives in degrees).
    """

    timestep_s: float
    solver_iterations: int
    znear_m: float
    zfar_m: float
    path_step_m: float
    ik_tolerance_m: float
    ik_tolerance_rad: float
    ik_restarts: int
    ik_damping: float
    settle_tolerance_rad: float
    settle_time_s: float
    park_q: tuple[float, ...]
    grip_force_n: float | None
    max_reach_m: float
    max_penetration_m: float
    noise: DepthNoiseModel


def check_common_settings(
    *,
    timestep_s: float,
    solver_iterations: int,
    znear_m: float,
    zfar_m: float,
    path_step_m: float,
    ik_tolerance_m: float,
    ik_tolerance_deg: float,
    ik_restarts: int,
    ik_damping: float,
    settle_tolerance_rad: float,
    settle_time_s: float,
    park_q: Sequence[float],
    grip_force_n: float | None,
    max_reach_m: float,
    max_penetration_m: float,
    depth_noise: Mapping[str, Any] | None,
) -> CommonSettings:
    """Check the shared ``sim`` keys; a bad one raises :class:`ConfigError` naming it."""
    positive = {
        "sim.timestep_s": timestep_s,
        "sim.path_step_m": path_step_m,
        "sim.ik_tolerance_m": ik_tolerance_m,
        "sim.ik_tolerance_deg": ik_tolerance_deg,
        "sim.ik_damping": ik_damping,
        "sim.settle_tolerance_rad": settle_tolerance_rad,
        "sim.max_reach_m": max_reach_m,
    }
    for key, value in positive.items():
        if not value > 0:
            raise ConfigError(f"{key}: expected > 0, got {value}")
    for key, count in (
        ("sim.solver_iterations", solver_iterations),
        ("sim.ik_restarts", ik_restarts),
    ):
        if count < 1:
            raise ConfigError(f"{key}: expected >= 1, got {count}")
    if not 0 < znear_m < zfar_m:
        raise ConfigError(f"sim.znear_m/zfar_m: need 0 < near < far, got {znear_m}, {zfar_m}")
    for key, value in (
        ("sim.settle_time_s", settle_time_s),
        ("sim.max_penetration_m", max_penetration_m),
    ):
        if value < 0:
            raise ConfigError(f"{key}: expected >= 0, got {value}")
    if len(park_q) != 7 or not all(math.isfinite(float(v)) for v in park_q):
        raise ConfigError(f"sim.park_q: expected 7 finite joint angles, got {list(park_q)}")
    if grip_force_n is not None and not grip_force_n > 0:
        raise ConfigError(f"sim.grip_force_n: expected > 0 or null, got {grip_force_n}")
    try:
        noise = DepthNoiseModel(**dict(depth_noise or {}))
    except TypeError as e:
        raise ConfigError(
            f"sim.depth_noise: {e}; valid keys are those of DepthNoiseModel"
        ) from None
    return CommonSettings(
        timestep_s=float(timestep_s),
        solver_iterations=int(solver_iterations),
        znear_m=float(znear_m),
        zfar_m=float(zfar_m),
        path_step_m=float(path_step_m),
        ik_tolerance_m=float(ik_tolerance_m),
        ik_tolerance_rad=math.radians(ik_tolerance_deg),
        ik_restarts=int(ik_restarts),
        ik_damping=float(ik_damping),
        settle_tolerance_rad=float(settle_tolerance_rad),
        settle_time_s=float(settle_time_s),
        park_q=tuple(float(v) for v in park_q),
        grip_force_n=None if grip_force_n is None else float(grip_force_n),
        max_reach_m=float(max_reach_m),
        max_penetration_m=float(max_penetration_m),
        noise=noise,
    )


# ---------------------------------------------------------------------------------------------
# IK with restarts, over an engine's single solve
# ---------------------------------------------------------------------------------------------

# Seed of the generator of the random restarts: fixed, so a trial is reproducible.
IK_RESTART_SEED = 12345


@dataclass(frozen=True)
class IKResult:
    """A joint solution and the hand-pose error it leaves (m, rad)."""

    q: Float
    pos_err_m: float
    rot_err_rad: float

    def within(self, tol_m: float, tol_rad: float) -> bool:
        """Whether both errors are at most the tolerances."""
        return self.pos_err_m <= tol_m and self.rot_err_rad <= tol_rad


def ik_starts(
    preferred: Sequence[Callable[[], Float]],
    n_starts: int,
    lower: Float,
    upper: Float,
) -> Iterator[Float]:
    """``n_starts`` IK starts: the ``preferred`` ones in order (each computed only when
    reached), then configurations drawn uniformly within ``[lower, upper]`` from a generator
    seeded with :data:`IK_RESTART_SEED`."""
    rng = np.random.default_rng(IK_RESTART_SEED)
    for k in range(n_starts):
        if k < len(preferred):
            yield np.asarray(preferred[k](), dtype=np.float64)
        else:
            yield rng.uniform(lower, upper)


def ik_with_restarts(
    solve_once: Callable[[Float, Float], IKResult], T_target: Float, starts: Iterable[Float]
) -> Iterator[IKResult]:
    """One refined solution per start, lazily and in order (``solve_once(T_target, q0)`` is
    the engine's single damped-least-squares solve). Results may be out of tolerance; the
    caller takes the first within it, or searches them all."""
    for q0 in starts:
        yield solve_once(T_target, q0)


# ---------------------------------------------------------------------------------------------
# Waypoints and verdict
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HandWaypoints:
    """Hand poses (``T_world_hand``) of the execution protocol, in order."""

    pregrasp: Float
    grasp: Float
    lifted: Float


def hand_waypoints(
    grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
) -> HandWaypoints:
    """Pre-grasp ``pregrasp_offset_m`` back along the approach axis, the grasp, and the lift.

    The lift raises the grasp pose by ``lift_height_m`` along world z, keeping orientation.
    """
    T_world_hand = grasp.T_world_gripper @ invert(gripper.T_hand_tcp)
    approach = grasp.T_world_gripper[:3, 2]
    pre = T_world_hand.copy()
    pre[:3, 3] -= protocol.pregrasp_offset_m * approach
    lifted = T_world_hand.copy()
    lifted[:3, 3] += (0.0, 0.0, protocol.lift_height_m)
    return HandWaypoints(pre, T_world_hand, lifted)


def approach_opening_m(grasp: Grasp, gripper: GripperSpec) -> float:
    """Opening of the hand during transit and approach: the planner's pre-shape, or fully open
    when the grasp has none; never beyond the gripper's range."""
    q = grasp.pregrasp_joint_positions
    if q is None:
        q = gripper.posture(gripper.open_amplitudes())
    lim = gripper.limits
    return float(np.clip(q, lim[:, 0], lim[:, 1])[:2].sum())


def hand_reach_m(grasp: Grasp, gripper: GripperSpec) -> float:
    """How far the hand in its pre-shape reaches in front of its root link along the approach
    (0.112 m for the open Franka Hand): the transit must clear the object by that much."""
    q = grasp.pregrasp_joint_positions
    if q is None:
        q = gripper.posture(gripper.open_amplitudes())
    # Posed with the TCP at T_hand_tcp, the hand's own frame is the world frame.
    pts = hand_hull_vertices_world(gripper, q, gripper.T_hand_tcp)
    return float(max(pts[:, 2].max(), 0.0))


def grip_force_n(configured_n: float | None, gripper: GripperSpec) -> float:
    """The grip force in use: the ``sim.grip_force_n`` override, else the gripper's own."""
    return configured_n if configured_n is not None else gripper.max_force_n


def interpolate_poses(T_a: Float, T_b: Float, step_m: float) -> list[Float]:
    """Straight-line poses from ``T_a`` to ``T_b`` (orientation kept from ``T_b``), at most
    ``step_m`` apart, excluding ``T_a`` and including ``T_b``."""
    d = np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])
    n = max(1, int(np.ceil(d / step_m)))
    out = []
    for i in range(1, n + 1):
        s = i / n
        out.append(make_pose(T_b[:3, :3], (1 - s) * T_a[:3, 3] + s * T_b[:3, 3]))
    return out


def stability_verdict(
    raise_m: float, fingers_touch_object: bool, protocol: ExecutionProtocol
) -> tuple[bool, str]:
    """Stable = still between the fingers and raised at least ``success_min_raise_m``."""
    if not fingers_touch_object:
        return False, f"dropped: no finger contact at the end (raised {raise_m * 100:.1f} cm)"
    if raise_m < protocol.success_min_raise_m:
        return False, (
            f"slipped: raised {raise_m * 100:.1f} cm < {protocol.success_min_raise_m * 100:.1f} cm"
        )
    return True, f"held: raised {raise_m * 100:.1f} cm"
