"""MuJoCo backend: a Franka Panda (pybullet_data's URDF compiled with MjSpec), table, tray, object.

Registered as ``sim: {name: mujoco}``. Importing this module does not import MuJoCo: the engine
is loaded when a backend is constructed, after :func:`headless_gl` chose EGL.

How a trial runs (see ``docs/simulators-mujoco.md`` for the settings and measurements):

* ``reset`` builds the model, places the object, parks the arm where none of the rig cameras
  sees it in front of the tray, and lets the object settle for ``settle_time_s``.
* ``render`` moves one world camera to each requested pose and renders colour, depth and
  segmentation; depth goes through :func:`taskgrasp_core.sensor.apply_depth_noise`.
* ``execute`` follows :func:`hand_waypoints`: a joint-space move to a pose above the pre-grasp,
  a straight descent to the pre-grasp, the straight approach, a force-limited close, the
  straight lift and the hold, every target tracked by position actuators from damped
  least-squares IK. The verdict is :func:`stability_verdict`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from taskgrasp_core.errors import ConfigError, InputError, SimulationError
from taskgrasp_core.geometry import (
    make_pose,
    quat_wxyz_from_matrix,
    transform_points,
)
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
from taskgrasp_plugins.simulators.common import (
    ARM_JOINTS,
    ARM_LOWER,
    ARM_UPPER,
    HAND_LINK,
    HOME_Q,
    headless_gl,
)
from taskgrasp_plugins.simulators.execution import (
    CHECK_EVERY_S,
    DIVERGED_QVEL,
    IKResult,
    check_common_settings,
    grip_force_n,
    hand_reach_m,
    hand_waypoints,
    ik_starts,
    ik_with_restarts,
    interpolate_poses,
    left_scene_reason,
    settle_failure,
    stability_verdict,
)
from taskgrasp_plugins.simulators.mujoco_hand import (
    FINGERTIP_REACH_M,
    MujocoPandaFingers,
    make_hand_driver,
)
from taskgrasp_plugins.simulators.mujoco_scene import (
    INTEGRATORS,
    OBJECT_BODY,
    PART_TEXTURE_PX,
    RENDER_CAMERA,
    PhysicsSettings,
    build_spec,
    compile_spec,
    part_geom_name,
    part_texture_name,
)
from taskgrasp_plugins.simulators.rendering import IdealRender, render_views
from taskgrasp_plugins.simulators.scene import check_object_placement, keypoints_at

Float = NDArray[np.float64]

# Arm folded back over the base, hand high and behind it: measured to leave the tray and the
# space 25 cm above it free of robot pixels in all four rig views (tests check this).
PARK_Q: tuple[float, ...] = (0.0, -1.3, 0.0, -2.9, 0.0, 1.75, 0.785)
# Cube that the MuJoCo convention flips: MuJoCo cameras look along -z with +y up.
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])


class _UnreachableError(Exception):
    """Internal: IK failed for a waypoint; becomes ``failed=True, reason='unreachable: ...'``."""


class _DivergedError(Exception):
    """Internal: the physics state became non-finite or MuJoCo flagged a bad state."""


def _rotvec(R: Float) -> Float:
    """Axis-angle vector of a rotation matrix (rad)."""
    return np.asarray(Rotation.from_matrix(R).as_rotvec(), dtype=np.float64)


# Arm joint position gains (N m/rad) and damping (N m s/rad), link 1 to 7.
ARM_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
ARM_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)


class MujocoPandaBackend:
    """The :class:`~taskgrasp_core.protocols.SimulatorBackend` on MuJoCo.

    Every keyword is a key of ``conf/sim/mujoco.yaml``; ``docs/simulators-mujoco.md`` gives each
    one's unit and why it has its default.
    """

    name = "mujoco"

    @checked("sim")
    def __init__(
        self,
        *,
        timestep_s: Annotated[float, Range(0.0, 0.05, low_open=True)] = 0.002,
        integrator: str = "implicitfast",
        solver_iterations: Annotated[int, Range(1, 10000)] = 50,
        ls_iterations: Annotated[int, Range(1, 10000)] = 20,
        cone: str = "elliptic",
        impratio: Annotated[float, Range(0.0, 100.0, low_open=True)] = 1.0,
        noslip_iterations: Annotated[int, Range(0, 1000)] = 10,
        finger_friction: Annotated[float, Range(0.0, 10.0)] = 1.0,
        torsional_friction_m: Annotated[float, Range(0.0, 1.0)] = 0.005,
        rolling_friction_m: Annotated[float, Range(0.0, 1.0)] = 0.0001,
        finger_condim: Annotated[int, Range(1, 6)] = 4,
        object_condim: Annotated[int, Range(1, 6)] = 4,
        table_friction: Annotated[float, Range(0.0, 10.0)] = 0.8,
        arm_kp: Annotated[Sequence[float], Range(0.0, 1e6, low_open=True)] = (
            4500.0,
            4500.0,
            3500.0,
            3500.0,
            2000.0,
            2000.0,
            2000.0,
        ),
        arm_kv: Annotated[Sequence[float], Range(0.0, 1e5)] = (
            450.0,
            450.0,
            350.0,
            350.0,
            200.0,
            200.0,
            200.0,
        ),
        finger_kp_n_m: Annotated[float, Range(0.0, 1e6, low_open=True)] = 5000.0,
        finger_kv_n_s_m: Annotated[float, Range(0.0, 1e5)] = 100.0,
        grip_force_n: Annotated[float, Range(0.0, 500.0, low_open=True)] | None = None,
        pad_timeconst_s: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.004,
        pad_solimp: Annotated[Sequence[float], Range(0.0, 1.0)] = (0.95, 0.99, 0.001),
        settle_time_s: Annotated[float, Range(0.0, 60.0)] = 1.0,
        park_q: Annotated[Sequence[float], Range(-3.2, 3.9)] = PARK_Q,
        max_reach_m: Annotated[float, Range(0.0, 1.5, low_open=True)] = 0.85,
        max_penetration_m: Annotated[float, Range(0.0, 0.1)] = 0.005,
        ik_tolerance_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.005,
        ik_tolerance_deg: Annotated[float, Range(0.0, 45.0, low_open=True)] = 3.0,
        ik_restarts: Annotated[int, Range(0, 1000)] = 8,
        ik_damping: Annotated[float, Range(0.0, 10.0, low_open=True)] = 0.05,
        path_step_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.003,
        transit_speed_rad_s: Annotated[float, Range(0.0, 10.0, low_open=True)] = 1.0,
        transit_clearance_m: Annotated[float, Range(0.0, 1.0)] = 0.08,
        settle_tolerance_rad: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.01,
        require_both_fingers: bool = False,
        support_stop_force_n: Annotated[float, Range(0.0, 1000.0)] = 5.0,
        render_max_width_px: Annotated[int, Range(16, 4096)] = 1280,
        render_max_height_px: Annotated[int, Range(16, 4096)] = 720,
        znear_m: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.01,
        zfar_m: Annotated[float, Range(0.0, 100.0, low_open=True)] = 5.0,
        depth_noise: Mapping[str, Any] | None = None,
        part_textures: bool = False,
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ConfigError(
                f"sim.integrator: expected one of {sorted(INTEGRATORS)}, got {integrator!r}"
            )
        if cone not in ("elliptic", "pyramidal"):
            raise ConfigError(f"sim.cone: expected 'elliptic' or 'pyramidal', got {cone!r}")
        for key, value in (("sim.arm_kp", arm_kp), ("sim.arm_kv", arm_kv)):
            if len(value) != 7:
                raise ConfigError(f"{key}: expected 7 values (one per arm joint), got {value}")
        if len(pad_solimp) != 3 or not 0 < pad_solimp[0] <= pad_solimp[1] < 1:
            raise ConfigError(
                f"sim.pad_solimp: expected (dmin, dmax, width_m) with 0 < dmin <= dmax < 1, got "
                f"{pad_solimp}"
            )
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
        self._noise = common.noise
        self._settings = PhysicsSettings(
            timestep_s=float(timestep_s),
            integrator=integrator,
            solver_iterations=int(solver_iterations),
            ls_iterations=int(ls_iterations),
            cone=cone,
            impratio=float(impratio),
            noslip_iterations=int(noslip_iterations),
            finger_friction=float(finger_friction),
            torsional_friction_m=float(torsional_friction_m),
            rolling_friction_m=float(rolling_friction_m),
            finger_condim=int(finger_condim),
            object_condim=int(object_condim),
            table_friction=float(table_friction),
            arm_kp=tuple(float(v) for v in arm_kp),
            arm_kv=tuple(float(v) for v in arm_kv),
            finger_kp_n_m=float(finger_kp_n_m),
            finger_kv_n_s_m=float(finger_kv_n_s_m),
            default_grip_force_n=70.0 if grip_force_n is None else float(grip_force_n),
            pad_timeconst_s=float(pad_timeconst_s),
            pad_solimp=(float(pad_solimp[0]), float(pad_solimp[1]), float(pad_solimp[2])),
            render_max_width_px=int(render_max_width_px),
            render_max_height_px=int(render_max_height_px),
            znear_m=float(znear_m),
            zfar_m=float(zfar_m),
            part_textures=bool(part_textures),
        )
        self._grip_force_n = common.grip_force_n
        self._settle_time_s = common.settle_time_s
        self._park_q = np.asarray(common.park_q, dtype=np.float64)
        self._max_reach_m = common.max_reach_m
        self._max_penetration_m = common.max_penetration_m
        self._ik_tol_m = common.ik_tolerance_m
        self._ik_tol_rad = common.ik_tolerance_rad
        self._ik_restarts = common.ik_restarts
        self._ik_damping = common.ik_damping
        self._path_step_m = common.path_step_m
        self._transit_speed = float(transit_speed_rad_s)
        self._transit_clearance_m = float(transit_clearance_m)
        self._settle_tol_rad = common.settle_tolerance_rad
        self._require_both = bool(require_both_fingers)
        if not support_stop_force_n >= 0:
            raise ConfigError(
                f"sim.support_stop_force_n: expected >= 0 (0: never stop), got "
                f"{support_stop_force_n}"
            )
        self._support_stop_force_n = float(support_stop_force_n)

        headless_gl()
        import mujoco

        self._mj = mujoco
        self._model: Any = None
        self._data: Any = None
        self._scratch: Any = None
        self._kin: tuple[Any, Any] | None = None
        self._renderers: dict[tuple[int, int], Any] = {}
        self._scene: SceneSpec | None = None
        self._rng = np.random.default_rng(0)
        self._rest_com_z_m = 0.0
        self._check_every = 1

    # ----------------------------------------------------------------------------------------
    # Scene
    # ----------------------------------------------------------------------------------------

    def reset(self, scene: SceneSpec, seed: int) -> SceneState:
        """Build the trial's model, check the object pose, park the arm and settle."""
        self._check_pose(scene)
        self._free_model()
        mj = self._mj
        spec = build_spec(
            mj, self._settings, scene.layout, scene.object, scene.T_world_obj, scene.hand
        )
        self._model = compile_spec(spec)
        self._data = mj.MjData(self._model)
        self._scratch = mj.MjData(self._model)
        self._scene = scene
        self._rng = np.random.default_rng(seed)
        self._index(self._model)
        self._check_every = max(1, round(CHECK_EVERY_S / self._model.opt.timestep))

        d = self._data
        d.qpos[self._arm_qadr] = self._park_q
        d.ctrl[self._arm_act] = self._park_q
        self._fingers.open_fully(d)
        mj.mj_forward(self._model, d)
        try:
            self._step(int(round(self._settle_time_s / self._model.opt.timestep)))
        except _DivergedError as err:
            raise settle_failure(str(err)) from err
        self._rest_com_z_m = float(d.xipos[self._obj_body][2])
        return SceneState(T_world_obj=self.object_pose(), support_z_m=scene.layout.support_z_m)

    def _check_pose(self, scene: SceneSpec) -> None:
        """Reject object poses outside the arm's reach or sunk into the table or tray."""
        check_object_placement(scene, self._max_reach_m, self._max_penetration_m)

    def _index(self, model: Any) -> None:
        """Look up the addresses the backend uses, once per compiled model."""
        mj = self._mj
        jid = [model.joint(n).id for n in ARM_JOINTS]
        self._arm_qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self._arm_dadr = np.array([model.jnt_dofadr[j] for j in jid])
        self._arm_act = np.array([model.actuator(f"act_{n}").id for n in ARM_JOINTS])
        hand = None if self._scene is None else self._scene.hand
        self._fingers = make_hand_driver(model, hand)
        self._hand_body = model.body(HAND_LINK if hand is None else hand.root_link).id
        self._has_object = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, OBJECT_BODY) >= 0
        if not self._has_object:
            return
        self._obj_body = model.body(OBJECT_BODY).id
        geoms = np.flatnonzero(model.geom_bodyid == self._obj_body)
        self._obj_geoms = set(geoms.tolist())
        self._obj_visual_geoms = np.array(
            [g for g in geoms if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0]
        )
        self._all_finger_geoms = set().union(*self._fingers.geoms)
        self._robot_bodies = set(range(model.body("panda_link0").id, self._obj_body)) - {0}
        self._cam = model.camera(RENDER_CAMERA).id
        self._warn0 = self._warning_counts()

    def _require_scene(self) -> None:
        if self._model is None or self._scene is None:
            raise SimulationError("the MuJoCo backend has no scene yet: call reset() first")

    # ----------------------------------------------------------------------------------------
    # Rendering
    # ----------------------------------------------------------------------------------------

    def render(self, cameras: Sequence[CameraSpec]) -> tuple[RGBDView, ...]:
        """RGB, noisy depth and object mask per camera, at the camera's exact intrinsics."""
        self._require_scene()
        return render_views(cameras, self.render_ideal, self._noise, self._rng)

    def render_ideal(self, cam: CameraSpec) -> IdealRender:
        """RGB, noise-free depth along the optical axis (0 = no return) and object mask."""
        self._require_scene()
        mj, m, d = self._mj, self._model, self._data
        option = mj.MjvOption()
        option.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        intr = cam.intrinsics
        w, h = intr.width_px, intr.height_px
        self._check_intrinsics(cam)
        renderer = self._renderer(w, h)
        self._place_camera(cam)

        renderer.update_scene(d, camera=self._cam, scene_option=option)
        rgb = np.array(renderer.render(), dtype=np.uint8)
        renderer.enable_depth_rendering()
        renderer.update_scene(d, camera=self._cam, scene_option=option)
        depth = np.array(renderer.render(), dtype=np.float64)
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(d, camera=self._cam, scene_option=option)
        seg = np.array(renderer.render())
        renderer.disable_segmentation_rendering()

        far_m = m.vis.map.zfar * m.stat.extent
        depth = np.where(depth >= 0.999 * far_m, 0.0, depth)
        mask = (seg[..., 1] == int(mj.mjtObj.mjOBJ_GEOM)) & np.isin(
            seg[..., 0], self._obj_visual_geoms
        )
        return rgb, depth, mask

    def segmentation(self, camera: CameraSpec) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(geom id, body id) per pixel, -1 on background: for occlusion checks and debugging."""
        self._require_scene()
        mj, m, d = self._mj, self._model, self._data
        option = mj.MjvOption()
        option.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        intr = camera.intrinsics
        renderer = self._renderer(intr.width_px, intr.height_px)
        self._place_camera(camera)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(d, camera=self._cam, scene_option=option)
        seg = np.array(renderer.render())
        renderer.disable_segmentation_rendering()
        is_geom = seg[..., 1] == int(mj.mjtObj.mjOBJ_GEOM)
        geom = np.where(is_geom, seg[..., 0], -1).astype(np.int64)
        body = np.where(geom >= 0, m.geom_bodyid[np.maximum(geom, 0)], -1).astype(np.int64)
        return geom, body

    def light_count(self) -> int:
        """Number of lights in the current scene (for :meth:`set_lighting`)."""
        self._require_scene()
        return int(self._model.nlight)

    def set_lighting(
        self, directions: Float, diffuse: Float, ambient: float, headlight: float
    ) -> None:
        """Change the scene's lights for the renders that follow (training-data generation
        randomises them; the next :meth:`reset` restores the defaults).

        directions: (L, 3) light directions (normalised here), one per light of the scene.
        diffuse: (L,) grey diffuse intensity of each light in [0, 1].
        ambient, headlight: the headlight's ambient and diffuse grey levels in [0, 1].
        Raises :class:`InputError` naming the argument when a shape or value is wrong.
        """
        self._require_scene()
        m = self._model
        d = np.asarray(directions, dtype=np.float64)
        g = np.asarray(diffuse, dtype=np.float64)
        if d.shape != (m.nlight, 3) or g.shape != (m.nlight,):
            raise InputError(
                f"set_lighting: directions {d.shape} and diffuse {g.shape} must be "
                f"({m.nlight}, 3) and ({m.nlight},), one per light of the scene"
            )
        norms = np.linalg.norm(d, axis=1)
        if not np.all(np.isfinite(d)) or np.any(norms < 1e-9):
            raise InputError("set_lighting: every light direction must be a finite non-zero vector")
        for name, v in (("diffuse", g), ("ambient", ambient), ("headlight", headlight)):
            if not np.all(np.isfinite(v)) or np.any(np.asarray(v) < 0) or np.any(np.asarray(v) > 1):
                raise InputError(f"set_lighting: {name} {v} must lie in [0, 1]")
        m.light_dir[:] = d / norms[:, None]
        m.light_diffuse[:] = np.repeat(g[:, None], 3, axis=1)
        m.vis.headlight.ambient[:] = ambient
        m.vis.headlight.diffuse[:] = headlight

    def set_part_textures(self, images: Sequence[NDArray[np.uint8] | None]) -> None:
        """Paint the object's parts for the renders that follow (training-data generation
        randomises them; the next :meth:`reset` restores plain part colours).

        images: one entry per part of the scene's object, in ``part_names`` order: an
            (S, S, 3) uint8 RGB image (S = ``PART_TEXTURE_PX``) replaces the part's colour,
            None keeps it plain.
        Needs ``part_textures=True`` (parts get texture coordinates only then). Raises
        :class:`InputError` naming the part when an entry has the wrong shape or type.
        """
        self._require_scene()
        assert self._scene is not None
        if not self._settings.part_textures:
            raise InputError(
                "set_part_textures: the backend was built with part_textures=False; "
                "construct it with part_textures=True"
            )
        m, mj = self._model, self._mj
        names = self._scene.object.part_names
        if len(images) != len(names):
            raise InputError(
                f"set_part_textures: expected {len(names)} images (one per part {names}), "
                f"got {len(images)}"
            )
        side = PART_TEXTURE_PX
        for p, (part, image) in enumerate(zip(names, images, strict=True)):
            geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, part_geom_name(part))
            tex = mj.mj_name2id(m, mj.mjtObj.mjOBJ_TEXTURE, part_texture_name(p))
            if geom < 0 or tex < 0:  # a part without faces has no geom
                continue
            if image is None:
                pixels = np.full((side, side, 3), 255, np.uint8)
                m.geom_rgba[geom] = self._scene.object.part_rgba[p]
            else:
                pixels = np.asarray(image)
                if pixels.shape != (side, side, 3) or pixels.dtype != np.uint8:
                    raise InputError(
                        f"set_part_textures: part {part!r}: expected a ({side}, {side}, 3) "
                        f"uint8 image, got {pixels.shape} {pixels.dtype}"
                    )
                m.geom_rgba[geom] = (1.0, 1.0, 1.0, 1.0)
            adr = int(m.tex_adr[tex])
            m.tex_data[adr : adr + pixels.size] = pixels.reshape(-1)
        # The renderers uploaded the old textures; new ones upload the model's.
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def robot_body_ids(self) -> frozenset[int]:
        """Body ids of the Panda in the current model (for :meth:`segmentation`)."""
        self._require_scene()
        return frozenset(self._robot_bodies)

    def _place_camera(self, cam: CameraSpec) -> None:
        """Put the world render camera at ``T_world_cam`` with the camera's vertical FOV.

        The renderer reads the camera pose from ``data.cam_xpos/cam_xmat`` (computed from the
        model at the next kinematics pass), so both are written; physics is not touched.
        """
        m, d, c = self._model, self._data, self._cam
        R_mj = cam.T_world_cam[:3, :3] @ _CV_TO_MJ
        m.cam_pos[c] = cam.T_world_cam[:3, 3]
        m.cam_quat[c] = quat_wxyz_from_matrix(R_mj)
        m.cam_fovy[c] = math.degrees(cam.intrinsics.vfov_rad)
        d.cam_xpos[c] = cam.T_world_cam[:3, 3]
        d.cam_xmat[c] = R_mj.reshape(-1)

    @staticmethod
    def _check_intrinsics(cam: CameraSpec) -> None:
        """MuJoCo renders square pixels with the principal point at the image centre only."""
        i = cam.intrinsics
        if (
            abs(i.fx_px - i.fy_px) > 1e-6 * i.fx_px
            or abs(i.cx_px - (i.width_px - 1) / 2) > 0.5
            or abs(i.cy_px - (i.height_px - 1) / 2) > 0.5
        ):
            raise InputError(
                f"camera {cam.name}: the MuJoCo backend renders square pixels with the principal "
                f"point at the image centre; got fx={i.fx_px}, fy={i.fy_px}, cx={i.cx_px}, "
                f"cy={i.cy_px} for {i.width_px}x{i.height_px}"
            )

    def _renderer(self, width_px: int, height_px: int) -> Any:
        s = self._settings
        if width_px > s.render_max_width_px or height_px > s.render_max_height_px:
            raise InputError(
                f"requested a {width_px}x{height_px} render; the off-screen buffer is "
                f"{s.render_max_width_px}x{s.render_max_height_px} (sim.render_max_width_px, "
                "sim.render_max_height_px)"
            )
        key = (width_px, height_px)
        if key not in self._renderers:
            self._renderers[key] = self._mj.Renderer(self._model, height_px, width_px)
        return self._renderers[key]

    # ----------------------------------------------------------------------------------------
    # Ground truth and kinematics
    # ----------------------------------------------------------------------------------------

    def object_pose(self) -> Float:
        """Current ``T_world_obj`` (the body frame is the object's mesh frame)."""
        self._require_scene()
        d, b = self._data, self._obj_body
        return make_pose(d.xmat[b].reshape(3, 3), d.xpos[b])

    def keypoints_world(self) -> Keypoints3D:
        """The object's keypoints at its current pose, confidence 1."""
        self._require_scene()
        assert self._scene is not None
        return keypoints_at(self._scene.object, self.object_pose())

    def hand_pose(self, joint_positions: Sequence[float]) -> Float:
        """``T_world_hand`` for 7 arm joint angles (rad), on a scratch state."""
        q = np.asarray(joint_positions, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise InputError(f"hand_pose: expected 7 finite joint angles, got {q.tolist()}")
        model, data = self._kinematics()
        data.qpos[self._kin_qadr] = q
        self._mj.mj_kinematics(model, data)
        b = self._kin_hand
        return make_pose(data.xmat[b].reshape(3, 3), data.xpos[b])

    def _kinematics(self) -> tuple[Any, Any]:
        """Model and scratch data for FK: the trial's model, or a robot-only one before reset."""
        if self._model is not None:
            self._kin_qadr, self._kin_hand = self._arm_qadr, self._hand_body
            return self._model, self._scratch
        if self._kin is None:
            spec = build_spec(self._mj, self._settings, SceneLayout(), None, None)
            model = compile_spec(spec)
            self._kin = (model, self._mj.MjData(model))
        model, data = self._kin
        self._kin_qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINTS])
        self._kin_hand = model.body(HAND_LINK).id
        return model, data

    def _fk(self, q: Float) -> Float:
        s = self._scratch
        s.qpos[self._arm_qadr] = q
        self._mj.mj_kinematics(self._model, s)
        b = self._hand_body
        return make_pose(s.xmat[b].reshape(3, 3), s.xpos[b])

    def _ik_once(self, T_target: Float, q0: Float, iters: int) -> IKResult:
        """Damped least squares on the panda_hand frame from ``q0``, clipped to joint limits:
        the single solve that ``execution.ik_with_restarts`` restarts.

        Returns the solution and its position (m) and orientation (rad) errors.
        """
        mj, m, s = self._mj, self._model, self._scratch
        lo, hi = np.asarray(ARM_LOWER), np.asarray(ARM_UPPER)
        q = np.clip(q0, lo, hi)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        lam2 = self._ik_damping**2
        err_p = err_r = float("inf")
        for _ in range(iters):
            s.qpos[self._arm_qadr] = q
            mj.mj_kinematics(m, s)
            mj.mj_comPos(m, s)
            b = self._hand_body
            R = s.xmat[b].reshape(3, 3)
            e = np.concatenate([T_target[:3, 3] - s.xpos[b], _rotvec(T_target[:3, :3] @ R.T)])
            err_p, err_r = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if err_p < 0.2 * self._ik_tol_m and err_r < 0.2 * self._ik_tol_rad:
                break
            mj.mj_jacBody(m, s, jacp, jacr, b)
            J = np.vstack([jacp[:, self._arm_dadr], jacr[:, self._arm_dadr]])
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
            step = np.max(np.abs(dq))
            if step > 0.3:
                dq *= 0.3 / step
            q = np.clip(q + dq, lo, hi)
        return IKResult(q, err_p, err_r)

    def _ik(self, T_target: Float, q_seed: Float, iters: int = 150) -> Float:
        """IK with restarts: the seed first, then home, park and random configurations."""
        lo, hi = np.asarray(ARM_LOWER), np.asarray(ARM_UPPER)
        preferred = [lambda: q_seed, lambda: np.asarray(HOME_Q), lambda: self._park_q]
        starts = ik_starts(preferred, max(self._ik_restarts, len(preferred)), lo, hi)
        best: tuple[float, IKResult] | None = None
        n = 0
        for r in ik_with_restarts(lambda T, q0: self._ik_once(T, q0, iters), T_target, starts):
            n += 1
            if r.pos_err_m < self._ik_tol_m and r.rot_err_rad < self._ik_tol_rad:
                return r.q
            score = r.pos_err_m / self._ik_tol_m + r.rot_err_rad / self._ik_tol_rad
            if best is None or score < best[0]:
                best = (score, r)
        assert best is not None
        raise _UnreachableError(
            f"IK misses the hand pose at {np.round(T_target[:3, 3], 3).tolist()} by "
            f"{best[1].pos_err_m * 1000:.1f} mm / {math.degrees(best[1].rot_err_rad):.1f} deg "
            f"after {n} starts (tolerance {self._ik_tol_m * 1000:.0f} mm / "
            f"{math.degrees(self._ik_tol_rad):.0f} deg)"
        )

    # ----------------------------------------------------------------------------------------
    # Execution
    # ----------------------------------------------------------------------------------------

    def execute(
        self, grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
    ) -> ExecutionResult:
        """Run the protocol; unreachable poses and divergence end as ``failed`` results."""
        self._require_scene()
        phases: dict[str, float] = {}
        try:
            return self._execute(grasp, gripper, protocol, phases)
        except _UnreachableError as err:
            return ExecutionResult(
                stable=False,
                final_height_m=self._raise_m(),
                failed=True,
                reason=f"unreachable: {err}",
                phase_times_s=phases,
            )
        except (_DivergedError, self._mj.FatalError) as err:
            return ExecutionResult(
                stable=False,
                final_height_m=0.0,
                failed=True,
                reason=f"diverged: {err}",
                phase_times_s=phases,
            )

    def _execute(
        self,
        grasp: Grasp,
        gripper: GripperSpec,
        protocol: ExecutionProtocol,
        phases: dict[str, float],
    ) -> ExecutionResult:
        m, d = self._model, self._data
        wp = hand_waypoints(grasp, gripper, protocol)
        force_n = grip_force_n(self._grip_force_n, gripper)
        self._fingers.set_force_limit(m, force_n)

        # Solve the whole chain before moving, so an unreachable grasp costs no simulation.
        q_now = d.qpos[self._arm_qadr].copy()
        T_via = wp.pregrasp.copy()
        reach = hand_reach_m(grasp, gripper)
        T_via[:3, 3] = (wp.pregrasp[:3, 3][0], wp.pregrasp[:3, 3][1], self._via_height(wp, reach))
        q_via = self._ik(T_via, q_now)
        q_pre = self._ik(wp.pregrasp, q_via)
        q_grasp = self._ik(wp.grasp, q_pre)
        self._ik(wp.lifted, q_grasp)

        t0 = d.time
        self._fingers.command_preshape(d, grasp)
        self._move_joints(q_via)
        self._move_line(T_via, wp.pregrasp, q_via, protocol.approach_speed_m_s)
        phases["pregrasp"] = d.time - t0

        t0 = d.time
        # Force-controlled descent: fingertips that meet the table or tray stop the approach
        # there (a flat object is pinched with the fingertips on the support).
        q = self._move_line(
            wp.pregrasp,
            wp.grasp,
            q_pre,
            protocol.approach_speed_m_s,
            stop=self._fingertips_on_support,
        )
        phases["approach"] = d.time - t0

        t0 = d.time
        self._close(protocol.close_time_s)
        phases["close"] = d.time - t0
        contacts_obj, _ = self._finger_contacts()

        t0 = d.time
        # Lift from where the hand is: the planned grasp, or higher where the descent met the
        # support (starting from the planned pose would press the fingertips down again).
        T_grasp = self._fk(q)
        T_lifted = T_grasp.copy()
        T_lifted[2, 3] += protocol.lift_height_m
        self._move_line(T_grasp, T_lifted, q, protocol.lift_speed_m_s)
        phases["lift"] = d.time - t0

        t0 = d.time
        self._step(int(round(protocol.hold_time_s / m.opt.timestep)))
        phases["hold"] = d.time - t0

        _, touching = self._finger_contacts()
        touch = all(touching) if self._require_both else any(touching)
        raise_m = self._raise_m()
        stable, reason = stability_verdict(raise_m, touch, protocol)
        return ExecutionResult(
            stable=stable,
            final_height_m=raise_m,
            reason=reason,
            finger_contacts_obj=contacts_obj,
            phase_times_s=phases,
        )

    def set_gripper_width(self, width_m: float, settle_s: float = 0.5) -> float:
        """Command an opening between the pads, simulate ``settle_s``, return the measured one.

        The arm holds its current targets; the fingers push with at most the grip force in
        use (``grip_force_n``, or the last gripper's ``max_force_n``).
        """
        self._require_scene()
        if not isinstance(self._fingers, MujocoPandaFingers):
            raise SimulationError("set_gripper_width: the mounted hand is not a parallel jaw")
        self._fingers.command_width(self._data, width_m)
        try:
            self._step(max(1, int(round(settle_s / self._model.opt.timestep))))
        except _DivergedError as err:
            raise SimulationError(
                f"the simulation diverged while moving the fingers: {err}"
            ) from err
        return self.finger_width_m()

    def finger_width_m(self) -> float:
        """Current opening between the pads (sum of the two finger joints), m."""
        self._require_scene()
        if not isinstance(self._fingers, MujocoPandaFingers):
            raise SimulationError("finger_width_m: the mounted hand is not a parallel jaw")
        return self._fingers.width_m(self._data)

    def _via_height(self, wp: Any, reach_m: float = FINGERTIP_REACH_M) -> float:
        """Hand height for the transit: above the pre-grasp and clear of the object's top.

        The fingertips hang up to ``reach_m`` below the hand (pointing down; 0.112 m for the
        Franka Hand), so the hand goes that much plus ``transit_clearance_m`` above the
        object's highest point.
        """
        assert self._scene is not None
        hull = transform_points(self.object_pose(), np.vstack(self._scene.object.collision_hulls))
        top_z = float(hull[:, 2].max())
        return max(float(wp.pregrasp[2, 3]), top_z + reach_m + self._transit_clearance_m)

    def _raise_m(self) -> float:
        return float(self._data.xipos[self._obj_body][2]) - self._rest_com_z_m

    def _move_joints(self, q_target: Float) -> None:
        """Joint-space transit at ``transit_speed_rad_s`` (fastest joint), then settle."""
        d = self._data
        q_start = d.ctrl[self._arm_act].copy()
        duration = float(np.max(np.abs(q_target - q_start))) / self._transit_speed
        n = max(1, int(math.ceil(duration / self._model.opt.timestep / 10)))
        for i in range(1, n + 1):
            d.ctrl[self._arm_act] = q_start + (q_target - q_start) * (i / n)
            self._step(10)
        self._settle(q_target)

    def _move_line(
        self,
        T_from: Float,
        T_to: Float,
        q_seed: Float,
        speed_m_s: float,
        stop: Callable[[], bool] | None = None,
    ) -> Float:
        """Straight hand line, a few mm per IK target, each tracked for step/speed seconds.

        With ``stop``, checked every 5 steps, the hand halts where it is when it returns True.
        """
        d, dt = self._data, self._model.opt.timestep
        q = q_seed.copy()
        poses = interpolate_poses(T_from, T_to, self._path_step_m)
        seg_m = float(np.linalg.norm(T_to[:3, 3] - T_from[:3, 3])) / max(1, len(poses))
        n_steps = max(1, int(round(seg_m / max(speed_m_s, 1e-6) / dt)))
        for T in poses:
            r = self._ik_once(T, q, 50)
            q = r.q
            if r.pos_err_m > self._ik_tol_m or r.rot_err_rad > self._ik_tol_rad:
                q = self._ik(T, q)
            d.ctrl[self._arm_act] = q
            if stop is None:
                self._step(n_steps)
                continue
            for _ in range(0, n_steps, 5):
                self._step(5)
                if stop():
                    return self._halt()
        if stop is not None:  # the arm lags its targets: it meets the support while settling
            for _ in range(int(0.5 / dt / 5)):
                if np.max(np.abs(d.qpos[self._arm_qadr] - q)) < self._settle_tol_rad:
                    break
                self._step(5)
                if stop():
                    return self._halt()
        self._settle(q)
        return q

    def _halt(self) -> Float:
        """Hold the arm where it is now; returns that joint vector."""
        q = self._data.qpos[self._arm_qadr].copy()
        self._data.ctrl[self._arm_act] = q
        self._settle(q)
        return q

    def _fingertips_on_support(self) -> bool:
        """Do the fingers press on the table or tray with more than ``support_stop_force_n``
        (sum of contact normal forces)? Always False when that setting is 0."""
        if self._support_stop_force_n <= 0:
            return False
        m, d = self._model, self._data
        f6 = np.zeros(6)
        total = 0.0
        for k in range(d.ncon):
            a, b = int(d.contact.geom1[k]), int(d.contact.geom2[k])
            fingers = self._all_finger_geoms
            if (a in fingers and m.geom_bodyid[b] == 0) or (b in fingers and m.geom_bodyid[a] == 0):
                self._mj.mj_contactForce(m, d, k, f6)
                total += float(f6[0])
        return total > self._support_stop_force_n

    def _settle(self, q_target: Float, max_time_s: float = 0.5) -> None:
        """Step until the arm is within ``settle_tolerance_rad`` of the target (or time out)."""
        d, dt = self._data, self._model.opt.timestep
        for _ in range(int(max_time_s / dt / 10)):
            if np.max(np.abs(d.qpos[self._arm_qadr] - q_target)) < self._settle_tol_rad:
                return
            self._step(10)

    def _close(self, close_time_s: float) -> None:
        """Ramp the hand from its pre-shape to closed over 60 % of the close time, then hold
        at the force limit.

        The ramp keeps the pads from hitting the object at full actuator force (an impulse
        that knocks light objects away); once the target is far inside the object the
        actuator saturates at the grip force.
        """
        d, dt = self._data, self._model.opt.timestep
        n = max(1, int(round(close_time_s / dt)))
        n_ramp = max(1, int(0.6 * n))
        for i in range(1, n_ramp + 1):
            self._fingers.command_closing(d, i / n_ramp)
            self._step(1)
        self._fingers.command_closing(d, 1.0)
        self._step(n - n_ramp)

    def _finger_contacts(self) -> tuple[Float, tuple[bool, ...]]:
        """Finger-object contact points in the object frame, and which fingers touch."""
        return self._fingers.contacts(self._data, self._obj_geoms, self.object_pose())

    def _warning_counts(self) -> tuple[int, ...]:
        w = self._mj.mjtWarning
        kinds = (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC)
        return tuple(int(self._data.warning[int(k)].number) for k in kinds)

    def _step(self, n: int) -> None:
        """Advance ``n`` steps, checking the state every :data:`CHECK_EVERY_S` of simulated time.

        Raises :class:`_DivergedError` on a non-finite or flagged state, a runaway velocity or
        an object that left the scene, within ``CHECK_EVERY_S`` of it happening (a
        10 s hold is one call; checked only at its end, a fallen object was reported tens of
        metres below the table).
        """
        if n <= 0:
            return
        m, d = self._model, self._data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise _DivergedError(f"non-finite state at t = {d.time:.3f} s")
        done = 0
        while done < n:
            k = min(self._check_every, n - done)
            self._mj.mj_step(m, d, nstep=k)
            done += k
            self._check_state()

    def _check_state(self) -> None:
        """Raise :class:`_DivergedError` if the state is bad now (a few microseconds)."""
        d = self._data
        counts = self._warning_counts()
        if counts != self._warn0:
            self._warn0 = counts
            raise _DivergedError(
                f"MuJoCo flagged a bad state (qpos/qvel/qacc warnings {counts}) at t = "
                f"{d.time:.3f} s"
            )
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise _DivergedError(f"non-finite state at t = {d.time:.3f} s")
        if self._has_object and self._scene is not None:
            why = left_scene_reason(float(d.xipos[self._obj_body][2]), self._scene.layout, d.time)
            if why:
                raise _DivergedError(why)
        vmax = float(np.max(np.abs(d.qvel)))
        if vmax > DIVERGED_QVEL:
            raise _DivergedError(
                f"velocity {vmax:.0f} exceeds {DIVERGED_QVEL:.0f} at t = {d.time:.3f} s"
            )

    # ----------------------------------------------------------------------------------------
    # Lifetime
    # ----------------------------------------------------------------------------------------

    def _free_model(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        self._model = self._data = self._scratch = None

    def close(self) -> None:
        """Free the renderers (their GL contexts) and the model."""
        self._free_model()
        self._kin = None
        self._scene = None


@hookimpl
def taskgrasp_register_simulators() -> dict[str, type[MujocoPandaBackend]]:
    """Register the MuJoCo Panda backend under ``sim: {name: mujoco}``."""
    return {"mujoco": MujocoPandaBackend}


__all__ = ["PARK_Q", "MujocoPandaBackend", "taskgrasp_register_simulators"]
