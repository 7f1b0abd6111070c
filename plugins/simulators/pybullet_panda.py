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
import math
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError, InputError, SimulationError, UnreachableError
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
    hand_waypoints,
    interpolate_poses,
    panda_urdf_path,
    stability_verdict,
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
        ik_tolerance_m: largest position error of an accepted IK solution.
        ik_tolerance_deg: largest orientation error of an accepted IK solution.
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
        self._rng = np.random.default_rng(0)
        self._robot = self._object = self._static = -1
        self._arm_idx: list[int] = []
        self._finger_idx: list[int] = []
        self._hand_idx = -1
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
        """Reject an object out of reach or starting inside the support (UnreachableError).

        Same rule as the MuJoCo backend: the centre of mass within ``max_reach_m`` of the base
        axis; the lowest hull vertex at most ``max_penetration_m`` below the surface under it
        (the tray floor inside the tray's footprint, else the table top).
        """
        T = scene.T_world_obj
        com = transform_points(T, scene.object.com_obj[None])[0]
        r = float(np.hypot(com[0], com[1]))
        if r > self.max_reach_m:
            raise UnreachableError(
                f"object centre of mass is {r:.3f} m from the Panda's base axis; the backend "
                f"accepts at most sim.max_reach_m = {self.max_reach_m:.3f} m"
            )
        pts = transform_points(T, np.vstack(scene.object.collision_hulls))
        low = pts[int(np.argmin(pts[:, 2]))]
        lay = scene.layout
        inside = (
            abs(low[0] - lay.tray_center_xy_m[0]) <= lay.tray_size_m[0] / 2
            and abs(low[1] - lay.tray_center_xy_m[1]) <= lay.tray_size_m[1] / 2
        )
        surface = lay.support_z_m if inside else lay.table_top_z_m
        depth = surface - float(low[2])
        if depth > self.max_penetration_m:
            raise UnreachableError(
                f"object's lowest collision vertex is {depth * 1000:.1f} mm below the surface "
                f"under it (z = {surface:.3f} m); at most sim.max_penetration_m = "
                f"{self.max_penetration_m * 1000:.1f} mm is accepted"
            )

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
        T = self._hand_T()
        return (
            float(np.linalg.norm(T[:3, 3] - T_target[:3, 3])),
            rotation_angle_rad(T[:3, :3], T_target[:3, :3]),
        )

    def _ik(
        self, T_world_hand: Float, q_seed: Sequence[float], posture: bool = True
    ) -> tuple[Float, float, float]:
        """Joint angles reaching ``T_world_hand``, starting from ``q_seed``.

        PyBullet's null-space IK (limits, rest pose HOME_Q) gives a well-conditioned posture;
        it is re-run from its own answer until the pose error stops shrinking, because one
        call stops short of the target when the null-space term pulls away. Leaves the arm at
        the answer (callers restore the state they need). Along a path (``posture=False``)
        the seed is the previous waypoint's answer, so plain damped least squares from it
        keeps the posture and converges in one or two calls.
        Returns ``(q, pos_err_m, rot_err_rad)``.
        """
        p = self.pb
        pos = T_world_hand[:3, 3].tolist()
        quat = quat_xyzw_from_matrix(T_world_hand[:3, :3]).tolist()
        lower = list(ARM_LOWER) + [0.0, 0.0]
        upper = list(ARM_UPPER) + [FINGER_MAX_M, FINGER_MAX_M]
        ranges = [u - lo for u, lo in zip(upper, lower, strict=True)]
        fingers = [s[0] for s in self._call("getJointStates", self._robot, self._finger_idx)]
        self._set_arm(q_seed)
        best = (np.asarray(q_seed, dtype=np.float64), *self._pose_error(T_world_hand))
        for it in range(12):
            kw: dict[str, Any] = {"maxNumIterations": 200, "residualThreshold": 1e-7}
            if posture and it < 6:
                kw.update(
                    lowerLimits=lower,
                    upperLimits=upper,
                    jointRanges=ranges,
                    restPoses=list(HOME_Q) + fingers,
                )
            sol = self._call(
                "calculateInverseKinematics", self._robot, self._hand_idx, pos, quat, **kw
            )
            q = np.clip(np.asarray(sol[:7], dtype=np.float64), ARM_LOWER, ARM_UPPER)
            self._set_arm(q)
            e_pos, e_rot = self._pose_error(T_world_hand)
            if e_pos + 0.1 * e_rot < best[1] + 0.1 * best[2]:
                best = (q, e_pos, e_rot)
            if e_pos < 2e-4 and e_rot < 2e-3:
                break
        del p
        self._set_arm(best[0])
        return best

    def _ik_path(
        self, poses: Sequence[Float], q_seed: Sequence[float], what: str
    ) -> tuple[list[Float], str]:
        """IK along a list of hand poses, each seeded with the previous answer.

        Returns the joint path and "" or, at the first pose out of tolerance, the path so far
        and an ``unreachable: ...`` reason.
        """
        out: list[Float] = []
        q = np.asarray(q_seed, dtype=np.float64)
        for i, T in enumerate(poses):
            q, e_pos, e_rot = self._ik(T, q, posture=False)
            if e_pos > self.ik_tolerance_m or e_rot > self.ik_tolerance_rad:
                return out, (
                    f"unreachable: {what} waypoint {i + 1}/{len(poses)} missed by "
                    f"{e_pos * 1000:.1f} mm / {math.degrees(e_rot):.1f} deg"
                )
            out.append(q)
        return out, ""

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
        model = self._require_scene().object
        pts = transform_points(self.object_pose(), model.keypoints_obj)
        return Keypoints3D(
            names=tuple(model.keypoint_names),
            positions_world=pts,
            links=tuple(model.keypoint_links),
            confidence=np.ones(len(pts)),
        )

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

    def _track(self, q_path: Sequence[Float], seconds_per_waypoint: float) -> tuple[float, str]:
        """Follow a joint path under position control; returns (sim seconds, divergence)."""
        n = max(1, int(math.ceil(seconds_per_waypoint / self.timestep_s)))
        t = 0.0
        for q in q_path:
            self._hold_arm(q)
            self._step(n)
            t += n * self.timestep_s
            why = self._diverged()
            if why:
                return t, why
        return t, ""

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

        # Transit: place the arm at the pre-grasp with open fingers. Teleporting is exact and
        # costs no simulated time; if the open hand would intersect the object there, start
        # higher (straight above the pre-grasp) and come down, so nothing is swept through it.
        q_pre, e_pos, e_rot = self._ik(wp.pregrasp, HOME_Q)
        if e_pos > self.ik_tolerance_m or e_rot > self.ik_tolerance_rad:
            self._set_arm(start_q)
            return fail(
                f"unreachable: pre-grasp missed by {e_pos * 1000:.1f} mm / "
                f"{math.degrees(e_rot):.1f} deg"
            )
        self._set_arm(q_pre, fingers_m=FINGER_MAX_M)
        descend: list[Float] = []
        if self._touching():
            T_above = wp.pregrasp.copy()
            for _ in range(10):
                T_above[2, 3] += 0.03
                q_above, e_pos, e_rot = self._ik(T_above, q_pre)
                self._set_arm(q_above, fingers_m=FINGER_MAX_M)
                if e_pos <= self.ik_tolerance_m and not self._touching():
                    break
            else:
                self._set_arm(start_q)
                return fail("unreachable: no collision-free pose above the pre-grasp")
            descend, why = self._ik_path(
                interpolate_poses(T_above, wp.pregrasp, self.path_step_m), q_above, "descent"
            )
            if why:
                self._set_arm(start_q)
                return fail(why)
            self._set_arm(q_above, fingers_m=FINGER_MAX_M)
            q_pre = q_above
        approach, why = self._ik_path(
            interpolate_poses(wp.pregrasp, wp.grasp, self.path_step_m),
            descend[-1] if descend else q_pre,
            "approach",
        )
        lift, why_lift = self._ik_path(
            interpolate_poses(wp.grasp, wp.lifted, self.path_step_m),
            approach[-1] if approach else q_pre,
            "lift",
        )
        self._set_arm(q_pre, fingers_m=FINGER_MAX_M)
        if why or why_lift:
            return fail(why or why_lift)
        self._hold_arm(q_pre)
        self._command_fingers(FINGER_MAX_M, force_n=force, max_speed_m_s=0.2)
        dt_wp = self.path_step_m / protocol.approach_speed_m_s
        t, why = self._track(descend, dt_wp)
        times["pregrasp"] = t
        if why:
            return fail(why)
        t, why = self._track(approach, dt_wp)
        times["approach"] = t
        if why:
            return fail(why)

        n_close = max(1, int(round(protocol.close_time_s / self.timestep_s)))
        self._command_fingers(
            0.0, force_n=force, max_speed_m_s=FINGER_MAX_M / (0.5 * protocol.close_time_s)
        )
        self._step(n_close)
        times["close"] = n_close * self.timestep_s
        why = self._diverged()
        if why:
            return fail(why)
        contacts_world = self._finger_contacts_world()
        contacts_obj = transform_points(invert(self.object_pose()), contacts_world)

        t, why = self._track(lift, self.path_step_m / protocol.lift_speed_m_s)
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
