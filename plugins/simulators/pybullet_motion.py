"""PyBullet IK and motion planning: every joint path of one execution, before any stepping.

The restart strategy is the shared one (:func:`~taskgrasp_plugins.simulators.execution.
ik_starts` over :func:`~taskgrasp_plugins.simulators.execution.ik_with_restarts`); this
module adds PyBullet's first start (its null-space IK, a posture near ``HOME_Q``), the single
limit-aware solve on the numpy chain (:func:`~taskgrasp_plugins.simulators.
pybullet_kinematics.solve_dls`) and the choice among pre-grasp solutions.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import quat_xyzw_from_matrix
from taskgrasp_plugins.simulators.common import ARM_LOWER, ARM_UPPER, HOME_Q
from taskgrasp_plugins.simulators.execution import (
    HandWaypoints,
    IKResult,
    ik_starts,
    ik_with_restarts,
    interpolate_poses,
)
from taskgrasp_plugins.simulators.pybullet_kinematics import pose_error, solve_dls
from taskgrasp_plugins.simulators.pybullet_robot import PybulletPanda

Float = NDArray[np.float64]

# Largest joint change between two path waypoints (path_step_m apart, 5 mm by default). A 5 mm
# hand step normally moves a joint by well under 0.05 rad; a bigger change means the solver
# jumped to another arm configuration, which the controller would swing through. *ours*
MAX_JOINT_STEP_RAD = 0.2
# A plan whose every waypoint is solved to this fraction of the IK tolerance is taken at once;
# otherwise the other pre-grasp solutions are tried for a more exact one (MuJoCo's IK stops
# at the same 0.2). *ours*
PLAN_EXACT = 0.2
# Step of the search for a collision-free start straight above the pre-grasp. *ours*
RAISE_STEP_M = 0.03
_LOWER = np.asarray(ARM_LOWER, dtype=np.float64)
_UPPER = np.asarray(ARM_UPPER, dtype=np.float64)


@dataclass(frozen=True)
class Plan:
    """Joint paths of one execution: start (teleport), descent, approach, lift."""

    q_start: Float
    descend: list[Float]
    approach: list[Float]
    lift: list[Float]
    worst: float  # largest waypoint error, as a fraction of the tolerance (worse of m, rad)


@dataclass
class MotionPlanner:
    """Plans the protocol's joint paths for ``robot`` around body ``object_id``.

    ``approach_q`` is the hand's posture during transit and approach (the grasp's pre-shape;
    None leaves the hand as it is), used for the collision checks of the open hand.
    ``clear_z_m`` is a hand height at which the hand in that pre-shape clears the object by
    construction (its top plus the hand's reach, ``execution.hand_reach_m``): the search for a
    collision-free start above the pre-grasp goes at least that high.
    """

    robot: PybulletPanda
    object_id: int
    ik_tolerance_m: float
    ik_tolerance_rad: float
    ik_restarts: int
    ik_damping: float
    park_q: tuple[float, ...]
    path_step_m: float
    approach_q: Float | None = None
    clear_z_m: float = -math.inf

    def within(self, r: IKResult) -> bool:
        """Whether a solution is within the IK tolerance."""
        return r.within(self.ik_tolerance_m, self.ik_tolerance_rad)

    def miss(self, r: IKResult) -> str:
        """How far a solution misses, for a reason string."""
        return (
            f"misses by {r.pos_err_m * 1000:.1f} mm / {math.degrees(r.rot_err_rad):.1f} deg, "
            f"tolerance {self.ik_tolerance_m * 1000:.1f} mm / "
            f"{math.degrees(self.ik_tolerance_rad):.1f} deg"
        )

    def score(self, r: IKResult) -> float:
        """IK error as a fraction of the tolerance, the worse of position and orientation."""
        return max(r.pos_err_m / self.ik_tolerance_m, r.rot_err_rad / self.ik_tolerance_rad)

    def solve(self, T_world_hand: Float, q0: Float | Sequence[float]) -> IKResult:
        """Limit-aware damped least squares from ``q0`` (numpy chain; the sim is untouched)."""
        return solve_dls(
            self.robot.chain,
            T_world_hand,
            np.asarray(q0, dtype=np.float64),
            _LOWER,
            _UPPER,
            damping=self.ik_damping,
        )

    def null_space_ik(self, T_world_hand: Float) -> Float:
        """PyBullet's null-space IK from HOME_Q (joint limits, HOME_Q as rest pose), clipped.

        Used only as the first start: its posture is well conditioned and close to HOME_Q. One
        call stops short when the null-space term pulls away, so it is re-run from its own
        answer (at most 6 calls) while that improves; PyBullet applies the limits only through
        the null-space term, so the clipped answer can still leave the hand degrees off the
        target, and :meth:`solve` refines it. The arm's joint state is restored.
        """
        robot = self.robot
        saved = robot.arm_q()
        others = robot.other_q()
        lower = list(ARM_LOWER) + robot.other_lower
        upper = list(ARM_UPPER) + robot.other_upper
        pos = T_world_hand[:3, 3].tolist()
        quat = quat_xyzw_from_matrix(T_world_hand[:3, :3]).tolist()
        q = np.asarray(HOME_Q, dtype=np.float64)
        best, best_score = q, math.inf
        for _ in range(6):
            robot.set_arm(q)
            sol = robot.client.call(
                "calculateInverseKinematics",
                robot.body,
                robot.hand_idx,
                pos,
                quat,
                lowerLimits=lower,
                upperLimits=upper,
                jointRanges=[u - lo for u, lo in zip(upper, lower, strict=True)],
                restPoses=list(HOME_Q) + others,
                maxNumIterations=200,
                residualThreshold=1e-7,
            )
            q = np.clip(np.asarray(sol[:7], dtype=np.float64), _LOWER, _UPPER)
            _, e_pos, e_rot = pose_error(robot.chain.fk(q), T_world_hand)
            if e_pos + 0.1 * e_rot >= best_score:
                break
            best, best_score = q, e_pos + 0.1 * e_rot
            if e_pos < 2e-4 and e_rot < 2e-3:
                break
        robot.set_arm(saved)
        return best

    def ik(self, T_world_hand: Float, q_seed: Float | Sequence[float]) -> Iterator[IKResult]:
        """IK from ``ik_restarts`` starts, one refined result per start (lazily, in order).

        Starts, in order of preference: PyBullet's null-space answer (posture near HOME_Q),
        ``q_seed``, HOME_Q, ``park_q``, then the shared random restarts. Each is refined by
        :meth:`solve`; results may be out of tolerance (check with :meth:`within`).
        """
        preferred = [
            lambda: self.null_space_ik(T_world_hand),
            lambda: np.asarray(q_seed, dtype=np.float64),
            lambda: np.asarray(HOME_Q, dtype=np.float64),
            lambda: np.asarray(self.park_q, dtype=np.float64),
        ]
        starts = ik_starts(preferred, self.ik_restarts, _LOWER, _UPPER)
        return ik_with_restarts(self.solve, T_world_hand, starts)

    def ik_path(
        self, poses: Sequence[Float], q_seed: Float | Sequence[float], what: str
    ) -> tuple[list[Float], float, str]:
        """IK along a list of hand poses, each solved from the previous answer.

        No restarts along a path: a restart could land on another arm configuration and the
        controller would swing the arm between two waypoints. A waypoint out of tolerance, or one
        whose solution moves a joint more than ``MAX_JOINT_STEP_RAD`` from the previous
        waypoint's (the solver jumped configuration), ends the path with an
        ``unreachable: ...`` reason; the caller then tries another pre-grasp solution.
        Returns the joint path, the worst :meth:`score` along it, and "" or the reason.
        """
        out: list[Float] = []
        q = np.asarray(q_seed, dtype=np.float64)
        worst = 0.0
        for i, T in enumerate(poses):
            r = self.solve(T, q)
            worst = max(worst, self.score(r))
            at = f"{what} waypoint {i + 1}/{len(poses)}"
            if not self.within(r):
                return out, worst, f"unreachable: IK has no solution for {at} ({self.miss(r)})"
            jump = float(np.max(np.abs(r.q - q)))
            if jump > MAX_JOINT_STEP_RAD:
                return (
                    out,
                    worst,
                    (
                        f"unreachable: {at} needs a {jump:.2f} rad joint jump (more than "
                        f"{MAX_JOINT_STEP_RAD} rad per {self.path_step_m * 1000:.0f} mm step)"
                    ),
                )
            q = r.q
            out.append(q)
        return out, worst, ""

    def plan(self, wp: HandWaypoints, q_now: Float) -> tuple[Plan | None, str]:
        """Joint paths for the whole protocol, or None and why no solution exists.

        The pre-grasp IK solutions are tried in order (PyBullet's HOME_Q-like posture first)
        until one yields a complete descent/approach/lift chain whose every waypoint is solved
        to within ``PLAN_EXACT`` of the tolerance; failing that, the complete chain with the
        smallest worst waypoint error is taken. A pre-grasp posture with a joint at its limit
        often cannot follow the straight approach line exactly (seed 4 of the default sweep:
        joint 6 at 3.82 rad, the hand drifting to 2.5 deg off while still "within
        tolerance"), while another posture can. Leaves the arm where it was (``q_now``,
        hand as it was).
        """
        robot = self.robot
        hand_q = robot.hand.q()
        tried: list[Float] = []
        best: IKResult | None = None
        first_why = ""
        chosen: Plan | None = None
        try:
            for sol in self.ik(wp.pregrasp, q_now):
                if best is None or self.score(sol) < self.score(best):
                    best = sol
                # a solution within 0.05 rad (every joint) of one tried already is the same
                if not self.within(sol) or any(np.max(np.abs(sol.q - q)) < 0.05 for q in tried):
                    continue
                tried.append(sol.q)
                plan, why = self._plan_from(wp, sol)
                first_why = first_why or why
                if plan is not None and (chosen is None or plan.worst < chosen.worst):
                    chosen = plan
                if chosen is not None and chosen.worst <= PLAN_EXACT:
                    break
        finally:
            robot.set_arm(q_now, hand_q=hand_q)
        if chosen is not None:
            return chosen, ""
        if not tried:
            assert best is not None
            return None, (
                f"unreachable: IK has no solution for the pre-grasp at "
                f"{np.round(wp.pregrasp[:3, 3], 3).tolist()} (best of {self.ik_restarts} "
                f"starts: {self.miss(best)})"
            )
        n = len(tried)
        return None, f"{first_why}; same for all {n} pre-grasp solution{'s' * (n > 1)}"

    def _plan_from(self, wp: HandWaypoints, q_pre: IKResult) -> tuple[Plan | None, str]:
        """The protocol's joint paths starting from one pre-grasp solution.

        If the open hand at the pre-grasp intersects the object, the transit ends higher
        (straight above, raised in 3 cm steps until clear, at least 10 steps and up to
        ``clear_z_m``) and a descent path is added.
        """
        robot = self.robot
        worst = self.score(q_pre)
        robot.set_arm(q_pre.q, hand_q=self.approach_q)
        q_start = q_pre.q
        descend: list[Float] = []
        if robot.touching(self.object_id):
            T_above, q_above, clear = wp.pregrasp.copy(), q_pre.q, False
            rise_m = self.clear_z_m + RAISE_STEP_M - float(wp.pregrasp[2, 3])
            for _ in range(max(10, math.ceil(rise_m / RAISE_STEP_M))):
                T_above[2, 3] += RAISE_STEP_M
                r = self.solve(T_above, q_above)
                if not self.within(r):
                    break
                q_above = r.q
                robot.set_arm(q_above, hand_q=self.approach_q)
                if not robot.touching(self.object_id):
                    clear = True
                    break
            if not clear:
                return None, "unreachable: no collision-free pose above the pre-grasp"
            descend, w_descend, why = self.ik_path(
                interpolate_poses(T_above, wp.pregrasp, self.path_step_m), q_above, "descent"
            )
            if why:
                return None, why
            q_start, worst = q_above, w_descend
        approach, w_approach, why = self.ik_path(
            interpolate_poses(wp.pregrasp, wp.grasp, self.path_step_m),
            descend[-1] if descend else q_pre.q,
            "approach",
        )
        if why:
            return None, why
        lift, w_lift, why = self.ik_path(
            interpolate_poses(wp.grasp, wp.lifted, self.path_step_m), approach[-1], "lift"
        )
        if why:
            return None, why
        return Plan(q_start, descend, approach, lift, max(worst, w_approach, w_lift)), ""
