"""PyBullet backend: a Franka Panda, a table, a grey tray and one object.

The second physics engine of taskgrasp, with the contract of the MuJoCo backend
(:class:`~taskgrasp_core.protocols.SimulatorBackend`): same robot (pybullet_data's Panda URDF),
same scene geometry, same sensor noise model, same execution protocol (waypoints and verdict
from :mod:`taskgrasp_plugins.simulators.common`). Running a grasp in both engines therefore
measures how much a verdict depends on the physics engine rather than on the grasp.

PyBullet conventions handled here and nowhere else: quaternions are ``(x, y, z, w)``;
``getBasePositionAndOrientation`` reports the *inertial* frame of the base, not the link
frame; the view and projection matrices are OpenGL column-major; the Panda's finger ``mimic``
tag is ignored by PyBullet, so both fingers are commanded.

Importing this module does not import pybullet; ``reset`` connects a DIRECT (headless) client.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import math
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError, InputError, SimulationError
from taskgrasp_core.geometry import (
    invert,
    make_pose,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    rotation_angle_rad,
    transform_points,
)
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.sensor import DepthNoiseModel, apply_depth_noise
from taskgrasp_core.types import (
    CameraSpec,
    ExecutionProtocol,
    ExecutionResult,
    Grasp,
    GripperSpec,
    Keypoints3D,
    ObjectModel,
    RGBDView,
    SceneLayout,
    SceneSpec,
    SceneState,
)
from taskgrasp_plugins.simulators.common import (
    ARM_JOINTS,
    ARM_LOWER,
    ARM_UPPER,
    FINGER_JOINTS,
    FINGER_MAX_M,
    HAND_LINK,
    HOME_Q,
    HandWaypoints,
    approach_opening_m,
    check_object_placement,
    hand_waypoints,
    interpolate_poses,
    keypoints_at,
    panda_urdf_path,
    stability_verdict,
)
from taskgrasp_plugins.simulators.pybullet_kinematics import (
    IKResult,
    PandaChain,
    pose_error,
    solve_dls,
)

Float = NDArray[np.float64]

# Arm folded back over its base (joint 1 turned away from the tray): out of every rig camera's
# view, and far from the object while it settles. *ours*
PARK_Q: tuple[float, ...] = (2.6, -1.2, 0.0, -2.6, 0.0, 1.6, 0.785)
# The object must lie within this horizontal distance of the base axis (Panda reach ~0.855 m).
MAX_REACH_M = 0.85
# A hull vertex this far below the support plane means the object starts inside the tray/table.
MAX_PENETRATION_M = 0.005
TABLE_THICKNESS_M = 0.05
TABLE_RGBA = (0.55, 0.42, 0.30, 1.0)
TRAY_RGBA = (0.5, 0.5, 0.5, 1.0)
# Objects farther than this from the origin, or faster than this, have left the simulation.
DIVERGED_DISTANCE_M = 5.0
DIVERGED_SPEED_M_S = 50.0
# Largest joint change between two path waypoints (path_step_m apart, 5 mm by default). A 5 mm
# hand step normally moves a joint by well under 0.05 rad; a bigger change means the solver
# jumped to another arm configuration, which the controller would swing through. *ours*
MAX_JOINT_STEP_RAD = 0.2
# A plan whose every waypoint is solved to this fraction of the IK tolerance is taken at once;
# otherwise the other pre-grasp solutions are tried for a more exact one (MuJoCo's IK stops
# at the same 0.2). *ours*
PLAN_EXACT = 0.2
_LOWER = np.asarray(ARM_LOWER, dtype=np.float64)
_UPPER = np.asarray(ARM_UPPER, dtype=np.float64)


@functools.cache
def _panda_chain() -> PandaChain:
    """The Panda's base-to-hand chain from the URDF PyBullet loads (parsed once)."""
    return PandaChain(panda_urdf_path(), ARM_JOINTS, HAND_LINK)


@dataclass(frozen=True)
class _Plan:
    """Joint paths of one execution: start (teleport), descent, approach, lift."""

    q_start: Float
    descend: list[Float]
    approach: list[Float]
    lift: list[Float]
    worst: float  # largest waypoint error, as a fraction of the tolerance (worse of m, rad)


def tray_boxes(layout: SceneLayout) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """The tray as ``(center_world, half_extents)`` boxes: the floor and four walls.

    The floor covers the tray's whole footprint from the table top to ``support_z_m``; the
    walls stand on the table inside the footprint. As in the MuJoCo scene
    (:mod:`taskgrasp_plugins.simulators.mujoco_scene`), ``tray_wall_height_m`` is the tray's
    total height above the table. The walls at +-x span the full width, those at +-y fit
    between them.
    """
    cx, cy = layout.tray_center_xy_m
    sx, sy = layout.tray_size_m
    t = layout.tray_wall_thickness_m
    z0 = layout.table_top_z_m
    floor_h = layout.tray_floor_height_m
    wall_h = max(layout.tray_wall_height_m, floor_h)
    out: list[tuple[tuple[float, ...], tuple[float, ...]]] = [
        ((cx, cy, z0 + floor_h / 2), (sx / 2, sy / 2, floor_h / 2))
    ]
    for s in (-1.0, 1.0):
        out.append(((cx + s * (sx / 2 - t / 2), cy, z0 + wall_h / 2), (t / 2, sy / 2, wall_h / 2)))
        out.append(
            ((cx, cy + s * (sy / 2 - t / 2), z0 + wall_h / 2), (sx / 2 - t, t / 2, wall_h / 2))
        )
    return out


def _write_obj(path: Path, vertices: Float, faces: NDArray[np.int64]) -> None:
    """Write a triangle mesh as Wavefront OBJ (1-based indices)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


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
        solver_iterations: see above (``numSolverIterations``).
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

    def __init__(
        self,
        *,
        timestep_s: float = 1.0 / 240.0,
        solver_iterations: int = 150,
        finger_friction: float = 1.0,
        torsional_friction_m: float = 0.005,
        table_friction: float = 1.0,
        grip_force_n: float | None = None,
        settle_time_s: float = 1.0,
        path_step_m: float = 0.005,
        ik_tolerance_m: float = 0.005,
        ik_tolerance_deg: float = 3.0,
        ik_restarts: int = 8,
        ik_damping: float = 0.05,
        settle_tolerance_rad: float = 0.001,
        settle_timeout_s: float = 1.0,
        znear_m: float = 0.05,
        zfar_m: float = 3.0,
        depth_noise: Mapping[str, Any] | None = None,
        park_q: Sequence[float] = PARK_Q,
        max_reach_m: float = MAX_REACH_M,
        max_penetration_m: float = MAX_PENETRATION_M,
    ) -> None:
        if not timestep_s > 0:
            raise ConfigError(f"sim.timestep_s: expected > 0, got {timestep_s}")
        if solver_iterations < 1:
            raise ConfigError(f"sim.solver_iterations: expected >= 1, got {solver_iterations}")
        if not 0 < znear_m < zfar_m:
            raise ConfigError(f"sim.znear_m/zfar_m: need 0 < near < far, got {znear_m}, {zfar_m}")
        if path_step_m <= 0:
            raise ConfigError(f"sim.path_step_m: expected > 0, got {path_step_m}")
        if ik_restarts < 1:
            raise ConfigError(f"sim.ik_restarts: expected >= 1, got {ik_restarts}")
        if not ik_damping > 0:
            raise ConfigError(f"sim.ik_damping: expected > 0, got {ik_damping}")
        if not settle_tolerance_rad > 0 or settle_timeout_s < 0:
            raise ConfigError(
                f"sim.settle_tolerance_rad/settle_timeout_s: expected > 0 and >= 0, got "
                f"{settle_tolerance_rad}, {settle_timeout_s}"
            )
        try:
            self._noise = DepthNoiseModel(**dict(depth_noise or {}))
        except TypeError as e:
            raise ConfigError(
                f"sim.depth_noise: {e}; valid keys are those of DepthNoiseModel"
            ) from None
        self.timestep_s = float(timestep_s)
        self.solver_iterations = int(solver_iterations)
        self.finger_friction = float(finger_friction)
        self.torsional_friction_m = float(torsional_friction_m)
        self.table_friction = float(table_friction)
        self.grip_force_n = None if grip_force_n is None else float(grip_force_n)
        self.settle_time_s = float(settle_time_s)
        self.path_step_m = float(path_step_m)
        self.ik_tolerance_m = float(ik_tolerance_m)
        self.ik_tolerance_rad = math.radians(ik_tolerance_deg)
        self.ik_restarts = int(ik_restarts)
        self.ik_damping = float(ik_damping)
        self.settle_tolerance_rad = float(settle_tolerance_rad)
        self.settle_timeout_s = float(settle_timeout_s)
        self.znear_m = float(znear_m)
        self.zfar_m = float(zfar_m)
        if len(park_q) != 7:
            raise ConfigError(f"sim.park_q: expected 7 joint angles, got {list(park_q)}")
        self.park_q = tuple(float(v) for v in park_q)
        self.max_reach_m = float(max_reach_m)
        self.max_penetration_m = float(max_penetration_m)
        self._p: ModuleType | None = None
        self._cid = -1
        self._scene: SceneSpec | None = None
        # Each finger's opening during transit and approach (the grasp's pre-shape).
        self._approach_each_m = FINGER_MAX_M
        self._rng = np.random.default_rng(0)
        self._robot = self._object = self._static = -1
        self._arm_idx: list[int] = []
        self._finger_idx: list[int] = []
        self._hand_idx = -1
        self._chain = copy.copy(_panda_chain())  # own T_world_base, shared joint data
        self._T_obj_inertial = np.eye(4)
        self._rest_com_z_m = 0.0

    # ---------------------------------------------------------------------------------------
    # engine plumbing
    # ---------------------------------------------------------------------------------------

    @property
    def pb(self) -> ModuleType:
        """The pybullet module, once ``reset`` has connected."""
        if self._p is None or self._cid < 0:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return self._p

    def _connect(self) -> None:
        import pybullet

        self.close()
        self._p = pybullet
        self._cid = pybullet.connect(pybullet.DIRECT)
        if self._cid < 0:
            raise SimulationError("pybullet: could not connect a DIRECT client")

    def _call(self, fn: str, *args: Any, **kwargs: Any) -> Any:
        """Call a pybullet function on this backend's client."""
        return getattr(self.pb, fn)(*args, physicsClientId=self._cid, **kwargs)

    def close(self) -> None:
        """Disconnect the client; safe to call twice."""
        if self._p is not None and self._cid >= 0:
            with contextlib.suppress(self._p.error):
                self._p.disconnect(physicsClientId=self._cid)
        self._cid = -1

    def __del__(self) -> None:
        self.close()

    # ---------------------------------------------------------------------------------------
    # scene
    # ---------------------------------------------------------------------------------------

    def reset(self, scene: SceneSpec, seed: int) -> SceneState:
        """Build robot, table, tray and object; settle the object with the arm parked."""
        layout = scene.layout
        self._check_placement(scene)
        self._connect()
        self._scene = scene
        self._rng = np.random.default_rng(seed)
        p = self.pb
        self._call(
            "setPhysicsEngineParameter",
            fixedTimeStep=self.timestep_s,
            numSolverIterations=self.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        self._call("setGravity", 0.0, 0.0, -9.81)
        self._build_static(layout)
        self._load_robot(layout)
        for j in self._finger_idx:
            self._call(
                "changeDynamics",
                self._robot,
                j,
                lateralFriction=self.finger_friction,
                spinningFriction=self.torsional_friction_m,
            )
        self._set_arm(self.park_q, fingers_m=FINGER_MAX_M)
        self._hold_arm(self.park_q)
        self._command_fingers(FINGER_MAX_M, force_n=20.0, max_speed_m_s=0.2)
        self._object = self._build_object(scene.object, scene.T_world_obj)
        self._step(int(round(self.settle_time_s / self.timestep_s)))
        T = self.object_pose()
        if not np.all(np.isfinite(T)):
            raise SimulationError("pybullet: object pose diverged while settling")
        self._rest_com_z_m = float((T @ self._T_obj_inertial)[2, 3])
        del p
        return SceneState(T, layout.support_z_m)

    def _check_placement(self, scene: SceneSpec) -> None:
        """Reject an object out of reach or starting inside the support (UnreachableError)."""
        check_object_placement(scene, self.max_reach_m, self.max_penetration_m)

    def _load_robot_only(self) -> None:
        """A client with just the Panda (base at the origin), for kinematics before reset."""
        self._connect()
        self._load_robot(SceneLayout(table_top_z_m=0.0))

    def _load_robot(self, layout: SceneLayout) -> None:
        """Load the Panda URDF with a fixed base on the table top; index joints and links."""
        self._robot = self._call(
            "loadURDF",
            str(panda_urdf_path()),
            basePosition=(0.0, 0.0, layout.table_top_z_m),
            useFixedBase=True,
        )
        infos = [
            self._call("getJointInfo", self._robot, j)
            for j in range(self._call("getNumJoints", self._robot))
        ]
        joints = {i[1].decode(): i[0] for i in infos}
        links = {i[12].decode(): i[0] for i in infos}
        self._arm_idx = [joints[n] for n in ARM_JOINTS]
        self._finger_idx = [joints[n] for n in FINGER_JOINTS]
        self._hand_idx = links[HAND_LINK]
        # Place the numpy chain's base exactly where PyBullet put the URDF root, measured.
        chain = self._chain
        chain.T_world_base = np.eye(4)
        self._set_arm(HOME_Q)
        chain.T_world_base = self._hand_T() @ invert(chain.fk(HOME_Q))
        self._set_arm([0.0] * 7)

    def _build_static(self, layout: SceneLayout) -> None:
        """Table and tray as one static multibody of boxes."""
        tx, ty = layout.table_center_xy_m
        boxes = [
            (
                (tx, ty, layout.table_top_z_m - TABLE_THICKNESS_M / 2),
                (layout.table_size_m[0] / 2, layout.table_size_m[1] / 2, TABLE_THICKNESS_M / 2),
            )
        ]
        boxes += tray_boxes(layout)
        n = len(boxes)
        p = self.pb
        col = self._call(
            "createCollisionShapeArray",
            shapeTypes=[p.GEOM_BOX] * n,
            halfExtents=[list(h) for _, h in boxes],
            collisionFramePositions=[list(c) for c, _ in boxes],
        )
        vis = self._call(
            "createVisualShapeArray",
            shapeTypes=[p.GEOM_BOX] * n,
            halfExtents=[list(h) for _, h in boxes],
            visualFramePositions=[list(c) for c, _ in boxes],
            rgbaColors=[list(TABLE_RGBA)] + [list(TRAY_RGBA)] * (n - 1),
        )
        self._static = self._call("createMultiBody", 0.0, col, vis, (0.0, 0.0, 0.0))
        self._call("changeDynamics", self._static, -1, lateralFriction=self.table_friction)

    def _build_object(self, model: ObjectModel, T_world_obj: Float) -> int:
        """The object as a multibody: one link per collision hull, visuals per part.

        PyBullet sets friction per link, so hull ``i > 0`` becomes a massless-ish link fixed to
        the base (hull 0); the base carries the model's full mass and inertia. The render mesh
        is split by part into OBJ files so each part gets its ``part_rgba``.
        """
        p = self.pb
        evals, evecs = np.linalg.eigh(model.inertia_obj)
        if np.linalg.det(evecs) < 0:
            evecs[:, 2] *= -1.0
        self._T_obj_inertial = make_pose(evecs, model.com_obj)
        hulls = [
            self._call("createCollisionShape", p.GEOM_MESH, vertices=h.tolist())
            for h in model.collision_hulls
        ]
        with tempfile.TemporaryDirectory(prefix="taskgrasp_pb_") as tmp:
            files, colours = [], []
            for i, rgba in enumerate(model.part_rgba):
                faces = model.faces[model.face_parts == i]
                if len(faces) == 0:
                    continue
                path = Path(tmp) / f"part{i}.obj"
                _write_obj(path, model.vertices_obj, faces)
                files.append(str(path))
                colours.append([float(c) for c in rgba])
            vis = (
                self._call(
                    "createVisualShapeArray",
                    shapeTypes=[p.GEOM_MESH] * len(files),
                    fileNames=files,
                    rgbaColors=colours,
                )
                if files
                else -1
            )
        n_links = len(hulls) - 1
        link_mass_kg = 1e-6
        body = self._call(
            "createMultiBody",
            baseMass=model.mass_kg - n_links * link_mass_kg,
            baseCollisionShapeIndex=hulls[0],
            baseVisualShapeIndex=vis,
            basePosition=T_world_obj[:3, 3].tolist(),
            baseOrientation=quat_xyzw_from_matrix(T_world_obj[:3, :3]).tolist(),
            baseInertialFramePosition=model.com_obj.tolist(),
            baseInertialFrameOrientation=quat_xyzw_from_matrix(evecs).tolist(),
            linkMasses=[link_mass_kg] * n_links,
            linkCollisionShapeIndices=hulls[1:],
            linkVisualShapeIndices=[-1] * n_links,
            linkPositions=[[0.0, 0.0, 0.0]] * n_links,
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_links,
            linkInertialFramePositions=[model.com_obj.tolist()] * n_links,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_links,
            linkParentIndices=[0] * n_links,
            linkJointTypes=[p.JOINT_FIXED] * n_links,
            linkJointAxis=[[0.0, 0.0, 1.0]] * n_links,
        )
        self._call(
            "changeDynamics",
            body,
            -1,
            localInertiaDiagonal=np.maximum(evals, 1e-12).tolist(),
            lateralFriction=float(model.hull_friction[0]),
        )
        for i in range(n_links):
            self._call("changeDynamics", body, i, lateralFriction=float(model.hull_friction[i + 1]))
        return int(body)

    # ---------------------------------------------------------------------------------------
    # robot
    # ---------------------------------------------------------------------------------------

    def _set_arm(self, q: Sequence[float], fingers_m: float | None = None) -> None:
        """Teleport the arm (and optionally the fingers) to joint positions, at rest."""
        for j, v in zip(self._arm_idx, q, strict=True):
            self._call("resetJointState", self._robot, j, float(v), 0.0)
        if fingers_m is not None:
            for j in self._finger_idx:
                self._call("resetJointState", self._robot, j, float(fingers_m), 0.0)

    def _hold_arm(self, q: Sequence[float]) -> None:
        """Position-control the arm toward ``q`` with the URDF's effort limits."""
        p = self.pb
        self._call(
            "setJointMotorControlArray",
            self._robot,
            self._arm_idx,
            p.POSITION_CONTROL,
            targetPositions=[float(v) for v in q],
            forces=[87.0] * 4 + [12.0] * 3,
            positionGains=[0.3] * 7,
            velocityGains=[1.0] * 7,
        )

    def _command_fingers(self, each_m: float, force_n: float, max_speed_m_s: float) -> None:
        """Drive both finger joints (PyBullet ignores the URDF mimic) to ``each_m``."""
        p = self.pb
        for j in self._finger_idx:
            self._call(
                "setJointMotorControl2",
                self._robot,
                j,
                p.POSITION_CONTROL,
                targetPosition=float(each_m),
                force=float(force_n),
                maxVelocity=float(max_speed_m_s),
            )

    def _arm_q(self) -> Float:
        return np.array([s[0] for s in self._call("getJointStates", self._robot, self._arm_idx)])

    def finger_width_m(self) -> float:
        """Current opening between the pads (sum of both finger joints)."""
        return float(sum(s[0] for s in self._call("getJointStates", self._robot, self._finger_idx)))

    def set_gripper_width(self, width_m: float, settle_s: float = 0.5) -> float:
        """Command an opening between the pads, simulate ``settle_s``, return the measured one.

        Both fingers are driven to ``width_m / 2`` (clamped to the URDF's 0..0.04 m each) with
        the URDF's 20 N finger effort; the arm holds its current configuration.
        """
        each = float(np.clip(width_m / 2.0, 0.0, FINGER_MAX_M))
        self._hold_arm(self._arm_q())
        self._command_fingers(each, force_n=20.0, max_speed_m_s=0.2)
        self._step(max(1, int(round(settle_s / self.timestep_s))))
        return self.finger_width_m()

    def _hand_T(self) -> Float:
        st = self._call("getLinkState", self._robot, self._hand_idx, computeForwardKinematics=True)
        return make_pose(matrix_from_quat_xyzw(st[5]), st[4])

    def hand_pose(self, joint_positions: Sequence[float]) -> Float:
        """Forward kinematics of ``panda_hand`` for 7 arm joint angles; the state is restored."""
        q = np.asarray(joint_positions, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise InputError(f"hand_pose: expected 7 finite joint angles, got {q.tolist()}")
        if self._cid < 0:
            self._load_robot_only()
        saved = self._call("getJointStates", self._robot, self._arm_idx)
        self._set_arm(q)
        T = self._hand_T()
        for j, s in zip(self._arm_idx, saved, strict=True):
            self._call("resetJointState", self._robot, j, s[0], s[1])
        return T

    def _pose_error(self, T_target: Float) -> tuple[float, float]:
        """Hand-pose error of the *simulated* joint state (link state from PyBullet)."""
        T = self._hand_T()
        return (
            float(np.linalg.norm(T[:3, 3] - T_target[:3, 3])),
            rotation_angle_rad(T[:3, :3], T_target[:3, :3]),
        )

    def _within(self, r: IKResult) -> bool:
        return r.within(self.ik_tolerance_m, self.ik_tolerance_rad)

    def _miss(self, r: IKResult) -> str:
        return (
            f"misses by {r.pos_err_m * 1000:.1f} mm / {math.degrees(r.rot_err_rad):.1f} deg, "
            f"tolerance {self.ik_tolerance_m * 1000:.1f} mm / "
            f"{math.degrees(self.ik_tolerance_rad):.1f} deg"
        )

    def _score(self, r: IKResult) -> float:
        """IK error as a fraction of the tolerance, the worse of position and orientation."""
        return max(r.pos_err_m / self.ik_tolerance_m, r.rot_err_rad / self.ik_tolerance_rad)

    def _solve(self, T_world_hand: Float, q0: Sequence[float]) -> IKResult:
        """Limit-aware damped least squares from ``q0`` (numpy chain; the sim is untouched)."""
        return solve_dls(
            self._chain,
            T_world_hand,
            np.asarray(q0, dtype=np.float64),
            _LOWER,
            _UPPER,
            damping=self.ik_damping,
        )

    def _pybullet_null_space_ik(self, T_world_hand: Float) -> Float:
        """PyBullet's null-space IK from HOME_Q (joint limits, HOME_Q as rest pose), clipped.

        Used only as the first start: its posture is well conditioned and close to HOME_Q. One
        call stops short when the null-space term pulls away, so it is re-run from its own
        answer (at most 6 calls) while that improves; PyBullet applies the limits only through
        the null-space term, so the clipped answer can still leave the hand degrees off the
        target, and :meth:`_solve` refines it. The arm's joint state is restored.
        """
        saved = self._arm_q()
        fingers = [s[0] for s in self._call("getJointStates", self._robot, self._finger_idx)]
        lower = list(ARM_LOWER) + [0.0, 0.0]
        upper = list(ARM_UPPER) + [FINGER_MAX_M, FINGER_MAX_M]
        pos = T_world_hand[:3, 3].tolist()
        quat = quat_xyzw_from_matrix(T_world_hand[:3, :3]).tolist()
        q = np.asarray(HOME_Q, dtype=np.float64)
        best, best_score = q, math.inf
        for _ in range(6):
            self._set_arm(q)
            sol = self._call(
                "calculateInverseKinematics",
                self._robot,
                self._hand_idx,
                pos,
                quat,
                lowerLimits=lower,
                upperLimits=upper,
                jointRanges=[u - lo for u, lo in zip(upper, lower, strict=True)],
                restPoses=list(HOME_Q) + fingers,
                maxNumIterations=200,
                residualThreshold=1e-7,
            )
            q = np.clip(np.asarray(sol[:7], dtype=np.float64), _LOWER, _UPPER)
            _, e_pos, e_rot = pose_error(self._chain.fk(q), T_world_hand)
            if e_pos + 0.1 * e_rot >= best_score:
                break
            best, best_score = q, e_pos + 0.1 * e_rot
            if e_pos < 2e-4 and e_rot < 2e-3:
                break
        self._set_arm(saved)
        return best

    def _ik(self, T_world_hand: Float, q_seed: Sequence[float]) -> Iterator[IKResult]:
        """IK from ``ik_restarts`` starts, one refined result per start (lazily, in order).

        Starts, in order of preference: PyBullet's null-space answer (posture near HOME_Q),
        ``q_seed``, HOME_Q, ``park_q``, then configurations drawn uniformly within the joint
        limits (fixed generator, so a trial is reproducible). Each is refined by
        :meth:`_solve`; results may be out of tolerance (check with :meth:`_within`).
        """
        fixed = [
            lambda: self._pybullet_null_space_ik(T_world_hand),
            lambda: np.asarray(q_seed, dtype=np.float64),
            lambda: np.asarray(HOME_Q, dtype=np.float64),
            lambda: np.asarray(self.park_q, dtype=np.float64),
        ]
        rng = np.random.default_rng(12345)
        for k in range(self.ik_restarts):
            q0 = fixed[k]() if k < len(fixed) else rng.uniform(_LOWER, _UPPER)
            yield self._solve(T_world_hand, q0)

    def _ik_path(
        self, poses: Sequence[Float], q_seed: Sequence[float], what: str
    ) -> tuple[list[Float], float, str]:
        """IK along a list of hand poses, each solved from the previous answer.

        No restarts along a path: a restart could land on another arm configuration and the
        controller would swing the arm between two waypoints. A waypoint out of tolerance, or one
        whose solution moves a joint more than ``MAX_JOINT_STEP_RAD`` from the previous
        waypoint's (the solver jumped configuration), ends the path with an
        ``unreachable: ...`` reason; the caller then tries another pre-grasp solution.
        Returns the joint path, the worst :meth:`_score` along it, and "" or the reason.
        """
        out: list[Float] = []
        q = np.asarray(q_seed, dtype=np.float64)
        worst = 0.0
        for i, T in enumerate(poses):
            r = self._solve(T, q)
            worst = max(worst, self._score(r))
            at = f"{what} waypoint {i + 1}/{len(poses)}"
            if not self._within(r):
                return out, worst, f"unreachable: IK has no solution for {at} ({self._miss(r)})"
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

    def _plan(self, wp: HandWaypoints, q_now: Float) -> tuple[_Plan | None, str]:
        """Joint paths for the whole protocol, or None and why no solution exists.

        The pre-grasp IK solutions are tried in order (PyBullet's HOME_Q-like posture first)
        until one yields a complete descent/approach/lift chain whose every waypoint is solved
        to within ``PLAN_EXACT`` of the tolerance; failing that, the complete chain with the
        smallest worst waypoint error is taken. A pre-grasp posture with a joint at its limit
        often cannot follow the straight approach line exactly (seed 4 of the default sweep:
        joint 6 at 3.82 rad, the hand drifting to 2.5 deg off while still "within
        tolerance"), while another posture can. Leaves the arm where it was (``q_now``,
        fingers as they were).
        """
        fingers = [s[0] for s in self._call("getJointStates", self._robot, self._finger_idx)]
        tried: list[Float] = []
        best: IKResult | None = None
        first_why = ""
        chosen: _Plan | None = None
        try:
            for sol in self._ik(wp.pregrasp, q_now):
                if best is None or self._score(sol) < self._score(best):
                    best = sol
                # a solution within 0.05 rad (every joint) of one tried already is the same
                if not self._within(sol) or any(np.max(np.abs(sol.q - q)) < 0.05 for q in tried):
                    continue
                tried.append(sol.q)
                plan, why = self._plan_from(wp, sol)
                first_why = first_why or why
                if plan is not None and (chosen is None or plan.worst < chosen.worst):
                    chosen = plan
                if chosen is not None and chosen.worst <= PLAN_EXACT:
                    break
        finally:
            self._set_arm(q_now)
            for j, v in zip(self._finger_idx, fingers, strict=True):
                self._call("resetJointState", self._robot, j, float(v), 0.0)
        if chosen is not None:
            return chosen, ""
        if not tried:
            assert best is not None
            return None, (
                f"unreachable: IK has no solution for the pre-grasp at "
                f"{np.round(wp.pregrasp[:3, 3], 3).tolist()} (best of {self.ik_restarts} "
                f"starts: {self._miss(best)})"
            )
        n = len(tried)
        return None, f"{first_why}; same for all {n} pre-grasp solution{'s' * (n > 1)}"

    def _plan_from(self, wp: HandWaypoints, q_pre: IKResult) -> tuple[_Plan | None, str]:
        """The protocol's joint paths starting from one pre-grasp solution.

        If the open hand at the pre-grasp intersects the object, the transit ends higher
        (straight above, raised in 3 cm steps until clear) and a descent path is added.
        """
        worst = self._score(q_pre)
        self._set_arm(q_pre.q, fingers_m=self._approach_each_m)
        q_start, descend = q_pre.q, []
        if self._touching():
            T_above, q_above, clear = wp.pregrasp.copy(), q_pre.q, False
            for _ in range(10):
                T_above[2, 3] += 0.03
                r = self._solve(T_above, q_above)
                if not self._within(r):
                    break
                q_above = r.q
                self._set_arm(q_above, fingers_m=self._approach_each_m)
                if not self._touching():
                    clear = True
                    break
            if not clear:
                return None, "unreachable: no collision-free pose above the pre-grasp"
            descend, w_descend, why = self._ik_path(
                interpolate_poses(T_above, wp.pregrasp, self.path_step_m), q_above, "descent"
            )
            if why:
                return None, why
            q_start, worst = q_above, w_descend
        approach, w_approach, why = self._ik_path(
            interpolate_poses(wp.pregrasp, wp.grasp, self.path_step_m),
            descend[-1] if descend else q_pre.q,
            "approach",
        )
        if why:
            return None, why
        lift, w_lift, why = self._ik_path(
            interpolate_poses(wp.grasp, wp.lifted, self.path_step_m), approach[-1], "lift"
        )
        if why:
            return None, why
        return _Plan(q_start, descend, approach, lift, max(worst, w_approach, w_lift)), ""

    # ---------------------------------------------------------------------------------------
    # queries
    # ---------------------------------------------------------------------------------------

    def object_pose(self) -> Float:
        """Current ``T_world_obj`` (PyBullet reports the inertial frame; undo its offset)."""
        pos, quat = self._call("getBasePositionAndOrientation", self._object)
        T_world_inertial = make_pose(matrix_from_quat_xyzw(quat), pos)
        return T_world_inertial @ invert(self._T_obj_inertial)

    def keypoints_world(self) -> Keypoints3D:
        """Ground-truth keypoints of the object at its current pose (confidence 1)."""
        return keypoints_at(self._require_scene().object, self.object_pose())

    def _require_scene(self) -> SceneSpec:
        if self._scene is None:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return self._scene

    # ---------------------------------------------------------------------------------------
    # rendering
    # ---------------------------------------------------------------------------------------

    def _gl_matrices(self, cam: CameraSpec) -> tuple[list[float], list[float]]:
        """OpenGL view and projection matrices (column-major) for an OpenCV camera.

        View: the OpenGL camera looks down -z with y up, i.e. the OpenCV axes with y and z
        flipped. Projection: the exact pinhole intrinsics, principal point included, with the
        OpenCV convention that pixel centres lie on integer coordinates.
        """
        T_world_gl = cam.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0])
        view = invert(T_world_gl)
        k = cam.intrinsics
        w, h, n, f = k.width_px, k.height_px, self.znear_m, self.zfar_m
        proj = np.zeros((4, 4))
        proj[0, 0] = 2.0 * k.fx_px / w
        proj[0, 2] = 1.0 - (2.0 * k.cx_px + 1.0) / w
        proj[1, 1] = 2.0 * k.fy_px / h
        proj[1, 2] = (2.0 * k.cy_px + 1.0) / h - 1.0
        proj[2, 2] = -(f + n) / (f - n)
        proj[2, 3] = -2.0 * f * n / (f - n)
        proj[3, 2] = -1.0
        return view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist()

    def render_ideal(self, cam: CameraSpec) -> tuple[NDArray[np.uint8], Float, NDArray[np.bool_]]:
        """RGB, noise-free depth along the optical axis (0 = no return) and object mask."""
        p = self.pb
        view, proj = self._gl_matrices(cam)
        k = cam.intrinsics
        _, _, rgba, zbuf, seg = self._call(
            "getCameraImage",
            k.width_px,
            k.height_px,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER,
            shadow=0,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(k.height_px, k.width_px, 4)[..., :3]
        z = np.asarray(zbuf, dtype=np.float64).reshape(k.height_px, k.width_px)
        seg_ids = np.asarray(seg, dtype=np.int64).reshape(k.height_px, k.width_px)
        n, f = self.znear_m, self.zfar_m
        depth = f * n / (f - (f - n) * z)
        depth = np.where((seg_ids >= 0) & (z < 1.0), depth, 0.0)
        return np.ascontiguousarray(rgb), depth, seg_ids == self._object

    def render(self, cameras: Sequence[CameraSpec]) -> tuple[RGBDView, ...]:
        """One RGB-D view per camera, depth passed through the shared sensor noise model."""
        out = []
        for cam in cameras:
            rgb, depth, mask = self.render_ideal(cam)
            k = cam.intrinsics
            noisy, var = apply_depth_noise(
                depth, k.fx_px, k.fy_px, k.cx_px, k.cy_px, self._noise, self._rng
            )
            out.append(RGBDView(cam, rgb, noisy, mask, var))
        return tuple(out)

    # ---------------------------------------------------------------------------------------
    # execution
    # ---------------------------------------------------------------------------------------

    def _step(self, n: int) -> None:
        for _ in range(n):
            self._call("stepSimulation")

    def _diverged(self) -> str:
        """Why the simulation state is no longer physical, or "" if it is."""
        states = self._call("getJointStates", self._robot, self._arm_idx + self._finger_idx)
        if not all(math.isfinite(s[0]) and math.isfinite(s[1]) for s in states):
            return "diverged: non-finite robot joint state"
        pos, quat = self._call("getBasePositionAndOrientation", self._object)
        lin, ang = self._call("getBaseVelocity", self._object)
        vals = np.array([*pos, *quat, *lin, *ang], dtype=np.float64)
        if not np.all(np.isfinite(vals)):
            return "diverged: non-finite object state"
        if np.linalg.norm(pos) > DIVERGED_DISTANCE_M:
            return f"diverged: object flew to {np.linalg.norm(pos):.1f} m from the origin"
        if np.linalg.norm(lin) > DIVERGED_SPEED_M_S:
            return f"diverged: object speed {np.linalg.norm(lin):.0f} m/s"
        return ""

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
        n = max(1, int(math.ceil(seconds_per_waypoint / self.timestep_s)))
        t = 0.0
        for q in q_path:
            self._hold_arm(q)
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
            np.max(np.abs(self._arm_q() - target)) > self.settle_tolerance_rad
            and waited < self.settle_timeout_s
        ):
            self._step(chunk)
            waited += chunk * self.timestep_s
            why = self._diverged()
            if why:
                return t + waited, why
        t += waited
        e_pos, e_rot = self._pose_error(T_end)
        if e_pos <= self.ik_tolerance_m and e_rot <= self.ik_tolerance_rad:
            return t, ""
        if self._call("getContactPoints", self._robot, self._static) or self._call(
            "getContactPoints", self._robot, self._object
        ):
            return t, ""
        return t, (
            f"tracking: {what} ended {e_pos * 1000:.1f} mm / {math.degrees(e_rot):.1f} deg "
            f"from its target after settling {waited:.2f} s (IK solution exists; the joint "
            f"controller did not reach it)"
        )

    def _finger_contacts_world(self) -> Float:
        pts = [
            c[6]
            for j in self._finger_idx
            for c in self._call("getContactPoints", self._robot, self._object, linkIndexA=j)
        ]
        return np.asarray(pts, dtype=np.float64).reshape(-1, 3)

    def _touching(self, distance_m: float = 0.0) -> bool:
        """Whether any robot link is within ``distance_m`` of the object (no stepping)."""
        return bool(self._call("getClosestPoints", self._robot, self._object, distance_m))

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
        times: dict[str, float] = {}
        wp = hand_waypoints(grasp, gripper, protocol)
        force = self.grip_force_n if self.grip_force_n is not None else gripper.max_force_n
        start_q = self._arm_q()

        def fail(reason: str, stable: bool = False) -> ExecutionResult:
            return ExecutionResult(stable, self._raise_m(), True, reason, phase_times_s=times)

        # Plan every joint path first (no simulated time), so an unreachable grasp is told
        # apart from one the controller fails to follow, and costs no simulation.
        self._approach_each_m = approach_opening_m(grasp, gripper) / 2.0
        plan, why = self._plan(wp, start_q)
        if plan is None:
            return fail(why)
        # Transit: place the arm at the start with open fingers. Teleporting is exact and costs
        # no simulated time; the start is the pre-grasp, or straight above it if the open hand
        # would intersect the object there, so nothing is swept through it.
        self._set_arm(plan.q_start, fingers_m=self._approach_each_m)
        self._hold_arm(plan.q_start)
        self._command_fingers(self._approach_each_m, force_n=force, max_speed_m_s=0.2)
        dt_wp = self.path_step_m / protocol.approach_speed_m_s
        t, why = self._track(plan.descend, dt_wp, wp.pregrasp, "descent")
        times["pregrasp"] = t
        if why:
            return fail(why)
        if not plan.descend:
            e_pos, e_rot = self._pose_error(wp.pregrasp)
            if e_pos > self.ik_tolerance_m or e_rot > self.ik_tolerance_rad:
                raise SimulationError(
                    f"pre-grasp teleport landed {e_pos * 1000:.1f} mm / "
                    f"{math.degrees(e_rot):.1f} deg off: kinematic chain and engine disagree"
                )
        t, why = self._track(plan.approach, dt_wp, wp.grasp, "approach")
        times["approach"] = t
        if why:
            return fail(why)

        n_close = max(1, int(round(protocol.close_time_s / self.timestep_s)))
        self._command_fingers(
            0.0,
            force_n=force,
            max_speed_m_s=FINGER_MAX_M / (0.5 * protocol.close_time_s),
        )
        self._step(n_close)
        times["close"] = n_close * self.timestep_s
        why = self._diverged()
        if why:
            return fail(why)
        contacts_world = self._finger_contacts_world()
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
        touching = len(self._finger_contacts_world()) > 0
        stable, reason = stability_verdict(raise_m, touching, protocol)
        return ExecutionResult(
            stable,
            raise_m,
            failed=False,
            reason=reason,
            finger_contacts_obj=contacts_obj,
            phase_times_s=times,
        )

    def _raise_m(self) -> float:
        """Rise of the object's centre of mass above its settled height."""
        pos, _ = self._call("getBasePositionAndOrientation", self._object)
        z = float(pos[2])
        return z - self._rest_com_z_m if math.isfinite(z) else 0.0


@hookimpl
def taskgrasp_register_simulators() -> Mapping[str, type[PybulletPandaBackend]]:
    """Register the PyBullet Panda backend as ``sim.name: pybullet``."""
    return {"pybullet": PybulletPandaBackend}
