"""PyBullet backend: a Franka Panda, a table, a grey tray and one object.

The second physics engine of taskgrasp, with the contract of the MuJoCo backend
(:class:`~taskgrasp_core.protocols.SimulatorBackend`): same robot (pybullet_data's Panda URDF),
same scene geometry and colours (:mod:`~taskgrasp_plugins.simulators.scene`), same sensor
noise loop (:mod:`~taskgrasp_plugins.simulators.rendering`), same execution protocol, settings
checks, IK restarts, divergence thresholds and verdict
(:mod:`~taskgrasp_plugins.simulators.execution`). Running a grasp in both engines therefore
measures how much a verdict depends on the physics engine rather than on the grasp.

Split by job, as the MuJoCo backend is:

* :mod:`~taskgrasp_plugins.simulators.pybullet_scene`: the client, table, tray and object;
* :mod:`~taskgrasp_plugins.simulators.pybullet_robot`: the Panda (joints, motors) with the
  scene's hand mounted from its description, and
  :mod:`~taskgrasp_plugins.simulators.pybullet_hand`: that hand's driver (a parallel jaw's two
  fingers, or position motors and mimic followers for any other hand);
* :mod:`~taskgrasp_plugins.simulators.pybullet_kinematics` and
  :mod:`~taskgrasp_plugins.simulators.pybullet_motion`: the numpy chain, IK and path planning;
* :mod:`~taskgrasp_plugins.simulators.pybullet_render`: cameras;
* this module: the backend, i.e. reset, stepping, state checks and the execute sequence.

Importing this module does not import pybullet; ``reset`` connects a DIRECT (headless) client.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError, InputError, SimulationError
from taskgrasp_core.geometry import invert, make_pose, matrix_from_quat_xyzw, transform_points
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import (
    CameraSpec,
    ExecutionProtocol,
    ExecutionResult,
    Grasp,
    GripperSpec,
    Keypoints3D,
    RGBDView,
    SceneLayout,
    SceneSpec,
    SceneState,
)
from taskgrasp_core.validation import Range, checked
from taskgrasp_plugins.simulators.execution import (
    CHECK_EVERY_S,
    check_common_settings,
    grip_force_n,
    hand_reach_m,
    hand_waypoints,
    left_scene_reason,
    runaway_reason,
    settle_failure,
    stability_verdict,
)
from taskgrasp_plugins.simulators.pybullet_hand import FINGER_EFFORT_N, PybulletPandaFingers
from taskgrasp_plugins.simulators.pybullet_motion import MotionPlanner
from taskgrasp_plugins.simulators.pybullet_render import render_ideal
from taskgrasp_plugins.simulators.pybullet_robot import PybulletPanda
from taskgrasp_plugins.simulators.pybullet_scene import (
    ObjectBody,
    PybulletClient,
    build_environment,
    build_object,
)
from taskgrasp_plugins.simulators.rendering import IdealRender, render_views
from taskgrasp_plugins.simulators.scene import check_object_placement, keypoints_at

Float = NDArray[np.float64]

# Arm folded back over its base (joint 1 turned away from the tray): out of every rig camera's
# view, and far from the object while it settles. *ours*
PARK_Q: tuple[float, ...] = (2.6, -1.2, 0.0, -2.6, 0.0, 1.6, 0.785)
# The object must lie within this horizontal distance of the base axis (Panda reach ~0.855 m).
MAX_REACH_M = 0.85
# A hull vertex this far below the support plane means the object starts inside the tray/table.
MAX_PENETRATION_M = 0.005


class PybulletPandaBackend:
    """Franka Panda in PyBullet, driven through the taskgrasp execution protocol.

    Every keyword is a ``sim`` config key (``conf/sim/pybullet.yaml``).

    Args:
        timestep_s: physics step; PyBullet's solver is tuned for 240 Hz.
        solver_iterations: constraint-solver iterations per step (PyBullet's default is
            50); more iterations keep stiff finger contacts from creeping during the hold.
        finger_friction: Coulomb friction of the finger pads. PyBullet multiplies the
            two bodies' coefficients, so with 1.0 a contact's friction is the object hull's.
        torsional_friction_m: spinning friction of the finger pads (m), resisting the object
            turning about the contact normal like a soft rubber pad. Bullet combines it as
            ``s_finger * mu_object``, so the effective value scales with the hull friction.
        table_friction: friction of table and tray (multiplied by the object's).
        grip_force_n: grip force per finger; None takes ``GripperSpec.max_force_n``.
        settle_time_s: simulated time the object is left to come to rest in ``reset``.
        path_step_m: spacing of the Cartesian waypoints of approach and lift.
        ik_tolerance_m: largest position error of an accepted IK solution, and of the hand
            pose reached in simulation at the end of each tracked path.
        ik_tolerance_deg: largest orientation error, likewise.
        ik_restarts: IK starts for the pre-grasp (PyBullet's null-space answer, the current
            arm, HOME_Q, ``park_q``, then random configurations within the limits).
        ik_damping: initial damping of the damped-least-squares IK (m; adapted per step).
        settle_tolerance_rad: the arm has settled at the end of a path when every joint is
            this close to its last target.
        settle_timeout_s: longest simulated wait for that settling; a hand still out of the IK
            tolerance afterwards ends the trial as ``tracking: ...``.
        znear_m: near clipping plane of the cameras.
        zfar_m: far clipping plane; farther surfaces return no depth.
        depth_noise: fields of :class:`~taskgrasp_core.sensor.DepthNoiseModel`; None = defaults.
        park_q: arm configuration while the object settles and the rig renders.
        max_reach_m: largest horizontal distance of the object's centre of mass from the base
            axis that ``reset`` accepts.
        max_penetration_m: deepest a hull vertex may start below the surface under it.
    """

    name = "pybullet"

    @checked("sim")
    def __init__(
        self,
        *,
        timestep_s: Annotated[float, Range(0.0, 0.05, low_open=True)] = 1.0 / 240.0,
        solver_iterations: Annotated[int, Range(1, 10000)] = 150,
        finger_friction: Annotated[float, Range(0.0, 10.0)] = 1.0,
        torsional_friction_m: Annotated[float, Range(0.0, 1.0)] = 0.005,
        table_friction: Annotated[float, Range(0.0, 10.0)] = 1.0,
        grip_force_n: Annotated[float, Range(0.0, 500.0, low_open=True)] | None = None,
        settle_time_s: Annotated[float, Range(0.0, 60.0)] = 1.0,
        path_step_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.005,
        ik_tolerance_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.005,
        ik_tolerance_deg: Annotated[float, Range(0.0, 45.0, low_open=True)] = 3.0,
        ik_restarts: Annotated[int, Range(0, 1000)] = 8,
        ik_damping: Annotated[float, Range(0.0, 10.0, low_open=True)] = 0.05,
        settle_tolerance_rad: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.001,
        settle_timeout_s: Annotated[float, Range(0.0, 60.0)] = 1.0,
        znear_m: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.05,
        zfar_m: Annotated[float, Range(0.0, 100.0, low_open=True)] = 3.0,
        depth_noise: Mapping[str, Any] | None = None,
        park_q: Annotated[Sequence[float], Range(-3.2, 3.9)] = PARK_Q,
        max_reach_m: Annotated[float, Range(0.0, 1.5, low_open=True)] = MAX_REACH_M,
        max_penetration_m: Annotated[float, Range(0.0, 0.1)] = MAX_PENETRATION_M,
    ) -> None:
        common = check_common_settings(
            timestep_s=timestep_s,
            solver_iterations=solver_iterations,
            znear_m=znear_m,
            zfar_m=zfar_m,
            path_step_m=path_step_m,
            ik_tolerance_m=ik_tolerance_m,
            ik_tolerance_deg=ik_tolerance_deg,
            ik_restarts=ik_restarts,
            ik_damping=ik_damping,
            settle_tolerance_rad=settle_tolerance_rad,
            settle_time_s=settle_time_s,
            park_q=park_q,
            grip_force_n=grip_force_n,
            max_reach_m=max_reach_m,
            max_penetration_m=max_penetration_m,
            depth_noise=depth_noise,
        )
        if settle_timeout_s < 0:
            raise ConfigError(f"sim.settle_timeout_s: expected >= 0, got {settle_timeout_s}")
        self._noise = common.noise
        self.timestep_s = common.timestep_s
        self.solver_iterations = common.solver_iterations
        self.finger_friction = float(finger_friction)
        self.torsional_friction_m = float(torsional_friction_m)
        self.table_friction = float(table_friction)
        self.grip_force_n = common.grip_force_n
        self.settle_time_s = common.settle_time_s
        self.path_step_m = common.path_step_m
        self.ik_tolerance_m = common.ik_tolerance_m
        self.ik_tolerance_rad = common.ik_tolerance_rad
        self.ik_restarts = common.ik_restarts
        self.ik_damping = common.ik_damping
        self.settle_tolerance_rad = common.settle_tolerance_rad
        self.settle_timeout_s = float(settle_timeout_s)
        self.znear_m = common.znear_m
        self.zfar_m = common.zfar_m
        self.park_q = common.park_q
        self.max_reach_m = common.max_reach_m
        self.max_penetration_m = common.max_penetration_m
        self._client: PybulletClient | None = None
        self._robot: PybulletPanda | None = None
        self._scene: SceneSpec | None = None
        self._rng = np.random.default_rng(0)
        self._object = ObjectBody(-1, np.eye(4))
        self._static = -1
        self._rest_com_z_m = 0.0
        self._t_s = 0.0  # simulated time since reset
        self._check_every = max(1, round(CHECK_EVERY_S / self.timestep_s))

    # ---------------------------------------------------------------------------------------
    # engine plumbing
    # ---------------------------------------------------------------------------------------

    @property
    def pb(self) -> PybulletClient:
        """The connected client, once ``reset`` (or a kinematics query) has connected."""
        if self._client is None or self._client.cid < 0:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return self._client

    @property
    def robot(self) -> PybulletPanda:
        """The loaded Panda."""
        if self._robot is None:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return self._robot

    def close(self) -> None:
        """Disconnect the client; safe to call twice (and after a failed constructor)."""
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()

    def __del__(self) -> None:
        self.close()

    # ---------------------------------------------------------------------------------------
    # scene
    # ---------------------------------------------------------------------------------------

    def reset(self, scene: SceneSpec, seed: int) -> SceneState:
        """Build robot, table, tray and object; settle the object with the arm parked.

        An object that leaves the scene while it settles (falls off the table or through
        the support) raises :class:`SimulationError` ("... object left the scene ..."), as
        in the MuJoCo backend.
        """
        layout = scene.layout
        check_object_placement(scene, self.max_reach_m, self.max_penetration_m)
        self.close()
        self._client = client = PybulletClient()
        self._scene = scene
        self._rng = np.random.default_rng(seed)
        self._t_s = 0.0
        client.call(
            "setPhysicsEngineParameter",
            fixedTimeStep=self.timestep_s,
            numSolverIterations=self.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        client.call("setGravity", 0.0, 0.0, -9.81)
        self._static = build_environment(client, layout, self.table_friction)
        self._robot = robot = PybulletPanda(client, layout, scene.hand)
        robot.hand.set_friction(self.finger_friction, self.torsional_friction_m)
        robot.set_arm(self.park_q)
        robot.hold_arm(self.park_q)
        robot.hand.open_fully()
        self._object = build_object(client, scene.object, scene.T_world_obj)
        why = self._step_checked(int(round(self.settle_time_s / self.timestep_s)))
        if why:
            raise settle_failure(why)
        T = self.object_pose()
        if not np.all(np.isfinite(T)):
            raise settle_failure("non-finite object pose")
        self._rest_com_z_m = float((T @ self._object.T_obj_inertial)[2, 3])
        return SceneState(T, layout.support_z_m)

    # ---------------------------------------------------------------------------------------
    # queries
    # ---------------------------------------------------------------------------------------

    def object_pose(self) -> Float:
        """Current ``T_world_obj`` (PyBullet reports the inertial frame; undo its offset)."""
        pos, quat = self.pb.call("getBasePositionAndOrientation", self._object.body)
        T_world_inertial = make_pose(matrix_from_quat_xyzw(quat), pos)
        return T_world_inertial @ invert(self._object.T_obj_inertial)

    def keypoints_world(self) -> Keypoints3D:
        """Ground-truth keypoints of the object at its current pose (confidence 1)."""
        return keypoints_at(self._require_scene().object, self.object_pose())

    def _require_scene(self) -> SceneSpec:
        if self._scene is None:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return self._scene

    def hand_pose(self, joint_positions: Sequence[float]) -> Float:
        """Forward kinematics of the hand's root link (``panda_hand`` before a reset or without
        a hand description) for 7 arm joint angles; the state is restored."""
        q = np.asarray(joint_positions, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise InputError(f"hand_pose: expected 7 finite joint angles, got {q.tolist()}")
        if self._client is None or self._client.cid < 0:
            # A client with just the Panda (base at the origin), for kinematics before reset.
            self._client = PybulletClient()
            self._robot = PybulletPanda(self._client, SceneLayout(table_top_z_m=0.0))
        robot = self.robot
        saved = robot.arm_states()
        robot.set_arm(q)
        T = robot.hand_T()
        robot.restore_arm(saved)
        return T

    def _jaw(self, what: str) -> PybulletPandaFingers:
        hand = self.robot.hand
        if not isinstance(hand, PybulletPandaFingers):
            raise SimulationError(f"{what}: the mounted hand is not a parallel jaw")
        return hand

    def finger_width_m(self) -> float:
        """Current opening between the pads (sum of both finger joints)."""
        return self._jaw("finger_width_m").width_m()

    def set_gripper_width(self, width_m: float, settle_s: float = 0.5) -> float:
        """Command an opening between the pads, simulate ``settle_s``, return the measured one.

        Both fingers are driven to ``width_m / 2`` (clamped to the URDF's 0..0.04 m each) with
        the URDF's 20 N finger effort; the arm holds its current configuration.
        """
        robot = self.robot
        jaw = self._jaw("set_gripper_width")
        each = float(np.clip(width_m / 2.0, 0.0, jaw.max_each_m))
        robot.hold_arm(robot.arm_q())
        jaw.command_fingers(each, force_n=FINGER_EFFORT_N)
        self._step(max(1, int(round(settle_s / self.timestep_s))))
        return self.finger_width_m()

    # ---------------------------------------------------------------------------------------
    # rendering
    # ---------------------------------------------------------------------------------------

    def render_ideal(self, cam: CameraSpec) -> IdealRender:
        """RGB, noise-free depth along the optical axis (0 = no return) and object mask."""
        return render_ideal(self.pb, cam, self.znear_m, self.zfar_m, self._object.body)

    def render(self, cameras: Sequence[CameraSpec]) -> tuple[RGBDView, ...]:
        """One RGB-D view per camera, depth passed through the shared sensor noise model."""
        return render_views(cameras, self.render_ideal, self._noise, self._rng)

    # ---------------------------------------------------------------------------------------
    # stepping and state checks
    # ---------------------------------------------------------------------------------------

    def _step(self, n: int) -> None:
        client = self.pb
        drive = self.robot.hand.drive_followers
        for _ in range(n):
            drive()
            client.call("stepSimulation")
        self._t_s += n * self.timestep_s

    def _step_checked(self, n: int) -> str:
        """Step ``n`` times, checking the state every ``CHECK_EVERY_S``; "" or why it failed."""
        done = 0
        while done < n:
            k = min(self._check_every, n - done)
            self._step(k)
            done += k
            why = self._state_problem()
            if why:
                return why
        return ""

    def _diverged(self) -> str:
        """``diverged: <why>`` if the simulation state is no longer physical, or ""."""
        why = self._state_problem()
        return f"diverged: {why}" if why else ""

    def _state_problem(self) -> str:
        """Why the state is no longer physical (non-finite, runaway, object left the scene)."""
        if not self.robot.joints_finite():
            return "non-finite robot joint state"
        client = self.pb
        pos, quat = client.call("getBasePositionAndOrientation", self._object.body)
        lin, ang = client.call("getBaseVelocity", self._object.body)
        vals = np.array([*pos, *quat, *lin, *ang], dtype=np.float64)
        if not np.all(np.isfinite(vals)):
            return "non-finite object state"
        why = runaway_reason(pos, float(np.linalg.norm(lin)))
        if why:
            return why
        # The base position PyBullet reports is the centre of mass (the inertial frame).
        return left_scene_reason(float(pos[2]), self._require_scene().layout, self._t_s)

    # ---------------------------------------------------------------------------------------
    # execution
    # ---------------------------------------------------------------------------------------

    def _track(
        self, q_path: Sequence[Float], seconds_per_waypoint: float, T_end: Float, what: str
    ) -> tuple[float, str]:
        """Follow a joint path under position control, settle, and check the reached pose.

        Each waypoint is commanded for ``seconds_per_waypoint``. At the end the arm is left to
        settle (until every joint is within ``settle_tolerance_rad`` of the last target, at most
        ``settle_timeout_s``), then the hand pose of the *simulated* joint state is compared
        with ``T_end``. Returns (simulated seconds, "" or why): ``diverged: ...``, or
        ``tracking: ...`` when the path had an IK solution but the controller did not reach it.
        A hand held back by contact (fingers landing on the object, fingertips on the tray
        floor, a heavy object in the hand) is a physical outcome, not a tracking failure: the
        trial goes on, as in the MuJoCo backend.
        """
        robot = self.robot
        n = max(1, int(math.ceil(seconds_per_waypoint / self.timestep_s)))
        t = 0.0
        for q in q_path:
            robot.hold_arm(q)
            self._step(n)
            t += n * self.timestep_s
            why = self._diverged()
            if why:
                return t, why
        if not q_path:
            return t, ""
        target = np.asarray(q_path[-1])
        chunk = max(1, int(round(0.02 / self.timestep_s)))
        waited = 0.0
        while (
            np.max(np.abs(robot.arm_q() - target)) > self.settle_tolerance_rad
            and waited < self.settle_timeout_s
        ):
            self._step(chunk)
            waited += chunk * self.timestep_s
            why = self._diverged()
            if why:
                return t + waited, why
        t += waited
        e_pos, e_rot = robot.pose_error(T_end)
        if e_pos <= self.ik_tolerance_m and e_rot <= self.ik_tolerance_rad:
            return t, ""
        if robot.in_contact(self._static) or robot.in_contact(self._object.body):
            return t, ""
        return t, (
            f"tracking: {what} ended {e_pos * 1000:.1f} mm / {math.degrees(e_rot):.1f} deg "
            f"from its target after settling {waited:.2f} s (IK solution exists; the joint "
            f"controller did not reach it)"
        )

    def execute(
        self, grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
    ) -> ExecutionResult:
        """Pre-grasp, approach, close, lift, hold; never raises for a physical outcome."""
        self._require_scene()
        try:
            return self._execute(grasp, gripper, protocol)
        except (SimulationError, self.pb.error, FloatingPointError, ValueError) as e:
            return ExecutionResult(False, 0.0, failed=True, reason=f"diverged: {e}")

    def _execute(
        self, grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
    ) -> ExecutionResult:
        robot = self.robot
        times: dict[str, float] = {}
        wp = hand_waypoints(grasp, gripper, protocol)
        hand = robot.hand
        hand.set_force_limit(grip_force_n(self.grip_force_n, gripper))
        start_q = robot.arm_q()

        def fail(reason: str, stable: bool = False) -> ExecutionResult:
            return ExecutionResult(stable, self._raise_m(), True, reason, phase_times_s=times)

        # Plan every joint path first (no simulated time), so an unreachable grasp is told
        # apart from one the controller fails to follow, and costs no simulation.
        approach_q = hand.preshape_q(grasp, gripper)
        planner = MotionPlanner(
            robot,
            self._object.body,
            ik_tolerance_m=self.ik_tolerance_m,
            ik_tolerance_rad=self.ik_tolerance_rad,
            ik_restarts=self.ik_restarts,
            ik_damping=self.ik_damping,
            park_q=self.park_q,
            path_step_m=self.path_step_m,
            approach_q=approach_q,
            clear_z_m=self._object_top_z_m() + hand_reach_m(grasp, gripper),
        )
        plan, why = planner.plan(wp, start_q)
        if plan is None:
            return fail(why)
        # Transit: place the arm at the start with the hand in its pre-shape. Teleporting is
        # exact and costs no simulated time; the start is the pre-grasp, or straight above it if
        # the hand would intersect the object there, so nothing is swept through it.
        robot.set_arm(plan.q_start, hand_q=approach_q)
        robot.hold_arm(plan.q_start)
        hand.command_preshape(grasp, gripper)
        dt_wp = self.path_step_m / protocol.approach_speed_m_s
        t, why = self._track(plan.descend, dt_wp, wp.pregrasp, "descent")
        times["pregrasp"] = t
        if why:
            return fail(why)
        if not plan.descend:
            e_pos, e_rot = robot.pose_error(wp.pregrasp)
            if e_pos > self.ik_tolerance_m or e_rot > self.ik_tolerance_rad:
                raise SimulationError(
                    f"pre-grasp teleport landed {e_pos * 1000:.1f} mm / "
                    f"{math.degrees(e_rot):.1f} deg off: kinematic chain and engine disagree"
                )
        t, why = self._track(plan.approach, dt_wp, wp.grasp, "approach")
        times["approach"] = t
        if why:
            return fail(why)

        times["close"] = self._close(protocol.close_time_s)
        why = self._diverged()
        if why:
            return fail(why)
        contacts_world, _ = hand.contacts_world(self._object.body)
        contacts_obj = transform_points(invert(self.object_pose()), contacts_world)

        t, why = self._track(
            plan.lift, self.path_step_m / protocol.lift_speed_m_s, wp.lifted, "lift"
        )
        times["lift"] = t
        if why:
            return fail(why)

        n_hold = int(round(protocol.hold_time_s / self.timestep_s))
        chunk = max(1, int(round(0.25 / self.timestep_s)))
        done = 0
        while done < n_hold:
            k = min(chunk, n_hold - done)
            self._step(k)
            done += k
            why = self._diverged()
            if why:
                times["hold"] = done * self.timestep_s
                return fail(why)
        times["hold"] = n_hold * self.timestep_s

        raise_m = self._raise_m()
        touching = any(hand.contacts_world(self._object.body)[1])
        stable, reason = stability_verdict(raise_m, touching, protocol)
        return ExecutionResult(
            stable,
            raise_m,
            failed=False,
            reason=reason,
            finger_contacts_obj=contacts_obj,
            phase_times_s=times,
        )

    def _close(self, close_time_s: float) -> float:
        """Close the hand from its pre-shape: ``command_closing`` ramped over the driver's
        ``close_ramp_fraction`` of the close time (none for the Franka Hand, whose finger motors'
        speed limit ramps it), then held closed at the force limit. Returns the time taken."""
        hand = self.robot.hand
        n = max(1, int(round(close_time_s / self.timestep_s)))
        n_ramp = int(hand.close_ramp_fraction * n)
        for i in range(1, n_ramp + 1):
            hand.command_closing(i / n_ramp, close_time_s)
            self._step(1)
        hand.command_closing(1.0, close_time_s)
        self._step(n - n_ramp)
        return n * self.timestep_s

    def _object_top_z_m(self) -> float:
        """Highest point of the object's collision hulls at its current pose (m)."""
        hulls = np.vstack(self._require_scene().object.collision_hulls)
        return float(transform_points(self.object_pose(), hulls)[:, 2].max())

    def _raise_m(self) -> float:
        """Rise of the object's centre of mass above its settled height."""
        pos, _ = self.pb.call("getBasePositionAndOrientation", self._object.body)
        z = float(pos[2])
        return z - self._rest_com_z_m if math.isfinite(z) else 0.0


@hookimpl
def taskgrasp_register_simulators() -> Mapping[str, type[PybulletPandaBackend]]:
    """Register the PyBullet Panda backend as ``sim.name: pybullet``."""
    return {"pybullet": PybulletPandaBackend}
