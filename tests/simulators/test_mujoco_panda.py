"""MuJoCo Panda backend: kinematics, scene, rendering geometry, ground truth and execution.

Everything runs on a synthetic 3 x 12 x 4 cm box made here; the whole file takes well under a
minute on two CPU cores.
"""

from __future__ import annotations

import inspect
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError, InputError, UnreachableError
from taskgrasp_core.geometry import (
    invert,
    make_pose,
    matrix_from_quat_xyzw,
    rot_z,
    rotation_angle_rad,
    transform_points,
)
from taskgrasp_core.protocols import SimulatorBackend
from taskgrasp_core.types import (
    CameraSpec,
    ExecutionProtocol,
    Grasp,
    ObjectModel,
    SceneLayout,
    SceneSpec,
)
from taskgrasp_plugins.grippers.panda_spec import panda_grasp, panda_gripper_spec
from taskgrasp_plugins.simulators.common import HOME_Q, panda_urdf_path
from taskgrasp_plugins.simulators.mujoco_panda import (
    PARK_Q,
    MujocoPandaBackend,
    taskgrasp_register_simulators,
)

ROOT = Path(__file__).resolve().parents[2]
SIZE_M = np.array([0.03, 0.12, 0.04])
HALF_M = SIZE_M / 2
LAYOUT = SceneLayout()
YAW_RAD = 0.3
CENTER_XY_M = (0.5, 0.02)


def box_object(
    mass_kg: float = 0.15, friction: float = 0.8, size_m: np.ndarray = SIZE_M
) -> ObjectModel:
    """A box with its frame at the centre: one hull (its corners), one part, two end keypoints."""
    hx, hy, hz = np.asarray(size_m) / 2
    V = np.array(
        [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    )
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    sx, sy, sz = size_m
    inertia = mass_kg / 12 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    return ObjectModel(
        class_name="box",
        instance="test",
        vertices_obj=V,
        faces=F,
        part_names=("body",),
        face_parts=np.zeros(len(F), dtype=np.int64),
        keypoint_names=("end_a", "end_b"),
        keypoints_obj=np.array([[0.0, -hy, 0.0], [0.0, hy, 0.0]]),
        keypoint_links=((0, 1),),
        collision_hulls=(V.copy(),),
        hull_friction=np.array([friction]),
        mass_kg=mass_kg,
        com_obj=np.zeros(3),
        inertia_obj=inertia,
        part_rgba=np.array([[0.8, 0.2, 0.2, 1.0]]),
    )


def box_scene(xy_m: tuple[float, float] = CENTER_XY_M, drop_m: float = 0.002) -> SceneSpec:
    T = make_pose(rot_z(YAW_RAD), (xy_m[0], xy_m[1], LAYOUT.support_z_m + HALF_M[2] + drop_m))
    return SceneSpec(LAYOUT, box_object(), T)


def top_down_grasp(T_world_obj: np.ndarray, offset_world_m: np.ndarray | None = None) -> Grasp:
    """TCP at the box centre, approaching straight down, closing across the 3 cm side."""
    y = T_world_obj[:3, 0]
    z = np.array([0.0, 0.0, -1.0])
    R = np.column_stack([np.cross(y, z), y, z])
    p = T_world_obj[:3, 3] + (np.zeros(3) if offset_world_m is None else offset_world_m)
    empty = np.zeros((0, 3))
    return panda_grasp(make_pose(R, p), float(SIZE_M[0]), empty, empty, empty)


def box_surface_distance_m(points_obj: np.ndarray) -> np.ndarray:
    """|signed distance| of points (object frame) to the box surface."""
    q = np.abs(points_obj) - HALF_M
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return np.abs(outside + inside)


def back_project_world(cam: CameraSpec, depth_m: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    i = cam.intrinsics
    v, u = np.nonzero(pixels)
    d = depth_m[v, u]
    p_cam = np.stack([(u - i.cx_px) / i.fx_px * d, (v - i.cy_px) / i.fy_px * d, d], axis=1)
    return transform_points(cam.T_world_cam, p_cam)


@pytest.fixture(scope="module")
def backend() -> MujocoPandaBackend:
    b = MujocoPandaBackend(depth_noise={"enabled": False})
    yield b
    b.close()


@pytest.fixture(scope="module")
def settled(backend: MujocoPandaBackend) -> np.ndarray:
    """The box's settled pose; also leaves ``backend`` in the settled scene."""
    return backend.reset(box_scene(), seed=3).T_world_obj


def test_import_has_no_engine_side_effects() -> None:
    code = (
        "import sys, taskgrasp_plugins.simulators.mujoco_panda as m; "
        "print('mujoco' in sys.modules, m.taskgrasp_register_simulators()['mujoco'].__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "MujocoPandaBackend"]


def test_registration_and_protocol(backend: MujocoPandaBackend) -> None:
    assert taskgrasp_register_simulators() == {"mujoco": MujocoPandaBackend}
    assert isinstance(backend, SimulatorBackend)
    assert backend.name == "mujoco"


def test_config_file_matches_constructor() -> None:
    conf = yaml.safe_load((ROOT / "conf/sim/mujoco.yaml").read_text())
    assert conf.pop("name") == "mujoco"
    params = inspect.signature(MujocoPandaBackend.__init__).parameters
    kwargs = {k: p for k, p in params.items() if k != "self"}
    assert set(conf) == set(kwargs)
    for key, p in kwargs.items():
        assert p.kind is inspect.Parameter.KEYWORD_ONLY and p.annotation is not inspect._empty
        default = p.default
        if key == "depth_noise":
            from dataclasses import asdict

            from taskgrasp_core.sensor import DepthNoiseModel

            assert conf[key] == asdict(DepthNoiseModel())
        elif isinstance(default, tuple):
            assert conf[key] == pytest.approx(list(default)), key
        else:
            assert conf[key] == default, key


def test_fk_of_home_matches_pybullet(backend: MujocoPandaBackend) -> None:
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(panda_urdf_path()), useFixedBase=True, physicsClientId=cid)
        names = {pb.getJointInfo(robot, j, physicsClientId=cid)[12].decode(): j for j in range(12)}
        for j, q in enumerate(HOME_Q):
            pb.resetJointState(robot, j, q, physicsClientId=cid)
        state = pb.getLinkState(
            robot, names["panda_hand"], computeForwardKinematics=True, physicsClientId=cid
        )
        # linkWorldPosition/Orientation (indices 4, 5) are the URDF link frame.
        T_pb = make_pose(matrix_from_quat_xyzw(state[5]), state[4])
    finally:
        pb.disconnect(cid)
    T_mj = backend.hand_pose(HOME_Q)
    assert np.linalg.norm(T_mj[:3, 3] - T_pb[:3, 3]) < 1e-3
    assert math.degrees(rotation_angle_rad(T_mj, T_pb)) < 0.5
    # And the configuration is what HOME_Q promises: hand above the tray, pointing down.
    assert T_mj[2, 2] < -0.99


def test_box_settles_on_tray(backend: MujocoPandaBackend, settled: np.ndarray) -> None:
    assert settled[2, 3] == pytest.approx(LAYOUT.support_z_m + HALF_M[2], abs=3e-3)
    assert np.linalg.norm(settled[:2, 3] - CENTER_XY_M) < 3e-3
    assert math.degrees(rotation_angle_rad(settled, rot_z(YAW_RAD))) < 1.0


def test_depth_back_projects_onto_box_and_mask_covers_it(
    backend: MujocoPandaBackend, settled: np.ndarray
) -> None:
    views = backend.render(CameraRig().cameras(LAYOUT))
    assert len(views) == 4
    T_obj_world = invert(backend.object_pose())
    for v in views:
        i = v.camera.intrinsics
        assert v.rgb.shape == (i.height_px, i.width_px, 3)
        on_mask = v.mask & (v.depth_m > 0)
        assert on_mask.sum() > 500, v.camera.name
        p_obj = transform_points(T_obj_world, back_project_world(v.camera, v.depth_m, on_mask))
        dist = box_surface_distance_m(p_obj)
        assert np.median(dist) < 1e-3 and np.percentile(dist, 99) < 2e-3, v.camera.name
        # Every pixel whose depth lands on the box (off the tray) is in the mask, and back.
        every = v.depth_m > 0
        p_all = transform_points(T_obj_world, back_project_world(v.camera, v.depth_m, every))
        on_box = np.zeros_like(every)
        on_box[every] = np.all(np.abs(p_all) < HALF_M + 1e-3, axis=1)
        # (Grazing pixels the sensor model drops have no depth; compare where depth exists.)
        iou = (on_box & on_mask).sum() / (on_box | on_mask).sum()
        assert iou > 0.95, (v.camera.name, iou)
        # The box is red and the tray grey: the mask sees the box's colour.
        assert v.rgb[v.mask][:, 0].mean() > 2 * v.rgb[v.mask][:, 1].mean()


def test_depth_noise_is_seeded_and_applied() -> None:
    cam = CameraRig(width_px=160, height_px=90).cameras(LAYOUT)[0]
    out = []
    for _ in range(2):
        b = MujocoPandaBackend()
        b.reset(box_scene(), seed=11)
        out.append(b.render([cam])[0])
        b.close()
    assert np.array_equal(out[0].depth_m, out[1].depth_m)
    v = out[0]
    valid = v.depth_m > 0
    assert np.all(v.depth_var_m2[valid] > 0) and np.all(v.depth_var_m2[~valid] == 0)


def test_parked_arm_does_not_occlude_the_tray(
    backend: MujocoPandaBackend, settled: np.ndarray
) -> None:
    """No robot pixel lies in front of the far side of the volume 25 cm above the tray."""
    cx, cy = LAYOUT.tray_center_xy_m
    lx, ly = LAYOUT.tray_size_m
    lo = np.array([cx - lx / 2, cy - ly / 2, LAYOUT.support_z_m])
    hi = np.array([cx + lx / 2, cy + ly / 2, LAYOUT.support_z_m + 0.25])
    robot = list(backend.robot_body_ids())
    views = backend.render(CameraRig().cameras(LAYOUT))
    seen_robot = 0
    for v in views:
        _, body = backend.segmentation(v.camera)
        pix = np.isin(body, robot) & (v.depth_m > 0)
        seen_robot += int(pix.sum())
        i = v.camera.intrinsics
        vv, uu = np.nonzero(pix)
        dirs = (
            np.stack([(uu - i.cx_px) / i.fx_px, (vv - i.cy_px) / i.fy_px, np.ones(len(uu))], axis=1)
            @ v.camera.T_world_cam[:3, :3].T
        )
        o = v.camera.T_world_cam[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / dirs, (hi - o) / dirs
        t_in = np.nanmax(np.minimum(t1, t2), axis=1)
        t_out = np.nanmin(np.maximum(t1, t2), axis=1)
        crosses = (t_out >= t_in) & (t_out > 0)
        assert int(np.sum(crosses & (v.depth_m[vv, uu] < t_out))) == 0, v.camera.name
    assert seen_robot > 0  # the check looked at real robot pixels (the base behind the tray)
    assert np.allclose(backend._data.qpos[:7], PARK_Q, atol=0.02)


def test_keypoints_follow_pose(backend: MujocoPandaBackend, settled: np.ndarray) -> None:
    kp = backend.keypoints_world()
    assert kp.names == ("end_a", "end_b") and kp.links == ((0, 1),)
    assert np.all(kp.confidence == 1.0)
    axis = rot_z(YAW_RAD)[:, 1]
    expected = settled[:3, 3] + np.outer([-HALF_M[1], HALF_M[1]], axis)
    assert np.allclose(kp.positions_world, expected, atol=3e-3)
    assert np.allclose(
        kp.positions_world, transform_points(backend.object_pose(), box_object().keypoints_obj)
    )


def test_good_top_down_grasp_is_stable() -> None:
    b = MujocoPandaBackend(depth_noise={"enabled": False})
    T = b.reset(box_scene(), seed=0).T_world_obj
    result = b.execute(top_down_grasp(T), panda_gripper_spec(), ExecutionProtocol())
    assert result.stable and not result.failed, result.reason
    assert result.final_height_m >= 0.08
    assert set(result.phase_times_s) == {"pregrasp", "approach", "close", "lift", "hold"}
    assert result.phase_times_s["hold"] == pytest.approx(10.0, abs=0.01)
    # Contacts on both 3 cm faces (x = +-15 mm in the box frame).
    c = result.finger_contacts_obj
    assert len(c) >= 2
    assert np.all(np.abs(np.abs(c[:, 0]) - HALF_M[0]) < 2e-3)
    assert (c[:, 0] > 0).any() and (c[:, 0] < 0).any()
    # The keypoints rose with the object.
    assert b.keypoints_world().positions_world[:, 2].min() > T[2, 3] + 0.07
    b.close()


def test_grasp_on_air_is_not_stable() -> None:
    b = MujocoPandaBackend(depth_noise={"enabled": False})
    T = b.reset(box_scene(), seed=0).T_world_obj
    beside = T[:3, 1] * (HALF_M[1] + 0.05)  # 5 cm beyond the box's end
    result = b.execute(top_down_grasp(T, beside), panda_gripper_spec(), ExecutionProtocol())
    assert not result.stable and not result.failed
    assert result.final_height_m < 0.01
    assert len(result.finger_contacts_obj) == 0
    b.close()


def test_out_of_reach_object_raises(backend: MujocoPandaBackend) -> None:
    far = SceneSpec(LAYOUT, box_object(), make_pose(t=(0.95, 0.0, 0.2)))
    with pytest.raises(UnreachableError, match="max_reach_m"):
        backend.reset(far, seed=0)
    sunk = SceneSpec(LAYOUT, box_object(), make_pose(t=(0.5, 0.0, LAYOUT.support_z_m)))
    with pytest.raises(UnreachableError, match="below the surface"):
        backend.reset(sunk, seed=0)


def test_unreachable_grasp_and_divergence_end_as_failed() -> None:
    b = MujocoPandaBackend(depth_noise={"enabled": False})
    T = b.reset(box_scene(), seed=0).T_world_obj
    far = top_down_grasp(T, np.array([0.9, 0.0, 0.0]))
    result = b.execute(far, panda_gripper_spec(), ExecutionProtocol())
    assert result.failed and not result.stable
    assert result.reason.startswith("unreachable")
    b._data.qvel[:] = np.nan  # what a blown-up contact leaves behind
    result = b.execute(top_down_grasp(T), panda_gripper_spec(), ExecutionProtocol())
    assert result.failed and not result.stable
    assert result.reason.startswith("diverged")
    b.close()


def test_object_leaving_the_scene_is_caught_where_it_happens() -> None:
    """With the table and tray made non-colliding the box falls during the transit; the trial
    must end there, with the object reported just below the table, not tens of metres down."""
    b = MujocoPandaBackend(depth_noise={"enabled": False})
    T = b.reset(box_scene(), seed=0).T_world_obj
    m = b._model
    for name in (
        "table",
        "tray_floor",
        "tray_wall_xp",
        "tray_wall_xn",
        "tray_wall_yp",
        "tray_wall_yn",
    ):
        g = m.geom(name).id
        m.geom_contype[g] = m.geom_conaffinity[g] = 0
    result = b.execute(top_down_grasp(T), panda_gripper_spec(), ExecutionProtocol())
    assert result.failed and not result.stable
    assert result.reason.startswith("diverged: object left the scene"), result.reason
    z_m = float(result.reason.split("z = ")[1].split(" m")[0])
    assert LAYOUT.table_top_z_m - 0.5 < z_m < LAYOUT.table_top_z_m - 0.05
    assert "hold" not in result.phase_times_s and "lift" not in result.phase_times_s
    b.close()


def _finger_normal_forces_n(b: MujocoPandaBackend) -> list[float]:
    """Sum of the normal forces of each finger's contacts with the object (N)."""
    import mujoco

    m, d = b._model, b._data
    f6 = np.zeros(6)
    per = [0.0] * len(b._fingers.geoms)
    for k in range(d.ncon):
        g1, g2 = int(d.contact.geom1[k]), int(d.contact.geom2[k])
        for f, geoms in enumerate(b._fingers.geoms):
            if (g1 in geoms and g2 in b._obj_geoms) or (g2 in geoms and g1 in b._obj_geoms):
                mujoco.mj_contactForce(m, d, k, f6)
                per[f] += float(f6[0])
    return per


@pytest.mark.parametrize("grip_force_n", [70.0, 40.0])
def test_grasp_presses_a_thin_plate_with_the_grip_force(grip_force_n: float) -> None:
    """Force-controlled closing (the Franka Hand's grasp()): a 3 mm plate held up between the
    pads is pressed with the set grip force by each pad. A width servo aimed at 0 would press
    with 5,000 N/m x 3 mm = 15 N only."""
    size = np.array([0.003, 0.06, 0.03])
    obj = box_object(mass_kg=0.05, size_m=size)
    T0 = make_pose(rot_z(YAW_RAD), (*CENTER_XY_M, LAYOUT.support_z_m + size[2] / 2 + 0.001))
    b = MujocoPandaBackend(depth_noise={"enabled": False}, grip_force_n=grip_force_n)
    T = b.reset(SceneSpec(LAYOUT, obj, T0), seed=0).T_world_obj
    y = T[:3, 0]
    z = np.array([0.0, 0.0, -1.0])
    p = T[:3, 3].copy()
    p[2] = LAYOUT.support_z_m + 0.022  # fingertips 13 mm above the tray, pads on the plate
    empty = np.zeros((0, 3))
    g = panda_grasp(
        make_pose(np.column_stack([np.cross(y, z), y, z]), p),
        0.003,
        empty,
        empty,
        empty,
        pregrasp_opening_m=0.023,
    )
    result = b.execute(g, panda_gripper_spec(), ExecutionProtocol(hold_time_s=1.0))
    assert result.stable, result.reason
    per_finger = _finger_normal_forces_n(b)
    assert per_finger == pytest.approx([grip_force_n] * 2, rel=0.15), per_finger
    b.close()


def test_pad_contact_settings_are_checked_and_time_constant_floored() -> None:
    with pytest.raises(ConfigError, match="pad_solimp"):
        MujocoPandaBackend(pad_solimp=(0.99, 0.95, 0.001))
    b = MujocoPandaBackend(timestep_s=0.005, pad_timeconst_s=0.004)
    b.reset(box_scene(), seed=0)
    m = b._model
    pads = [p for p in range(m.npair) if m.pair(p).name.startswith("pair_")]
    assert pads and np.allclose(m.pair_solref[pads, 0], 0.01)
    b.close()


def test_random_lighting_changes_the_colours_only(backend: MujocoPandaBackend) -> None:
    from taskgrasp_plugins.keypoints.hourglass.datagen import random_lighting

    backend.reset(box_scene(), seed=3)
    cam = CameraRig().cameras(SceneLayout())[0]
    before = backend.render([cam])[0]
    n = backend.light_count()
    assert n >= 1
    dim = dict(directions=np.tile([0.0, 0.0, -1.0], (n, 1)), diffuse=np.full(n, 0.05))
    backend.set_lighting(**dim, ambient=0.1, headlight=0.05)
    dark = backend.render([cam])[0]
    # Same geometry: the mask and depth do not change; the image gets darker.
    assert np.array_equal(before.mask, dark.mask)
    assert np.allclose(before.depth_m, dark.depth_m)
    assert dark.rgb[before.mask].mean() < before.rgb[before.mask].mean() - 20
    with pytest.raises(InputError, match="one per light"):
        backend.set_lighting(np.zeros((n + 1, 3)), np.zeros(n + 1), 0.2, 0.2)
    with pytest.raises(InputError, match="diffuse"):
        backend.set_lighting(dim["directions"], np.full(n, 2.0), 0.2, 0.2)
    with pytest.raises(InputError, match="non-zero"):
        backend.set_lighting(np.zeros((n, 3)), dim["diffuse"], 0.2, 0.2)
    # The draws stay within what set_lighting accepts and point down; reset restores the lights.
    for s in range(20):
        lit = random_lighting(n, np.random.default_rng(s))
        assert np.all(lit["directions"][:, 2] <= -np.cos(np.radians(70)) + 1e-9)
        backend.set_lighting(**lit)
    backend.reset(box_scene(), seed=3)
    again = backend.render([cam])[0]
    assert np.abs(again.rgb.astype(int) - before.rgb.astype(int)).mean() < 1.0


def test_part_textures_paint_the_part_and_reset_restores_it() -> None:
    from taskgrasp_plugins.keypoints.hourglass.datagen import random_texture, random_textures
    from taskgrasp_plugins.simulators.mujoco_scene import PART_TEXTURE_PX, part_texcoords

    b = MujocoPandaBackend(depth_noise={"enabled": False}, part_textures=True)
    b.reset(box_scene(), seed=3)
    cam = CameraRig().cameras(SceneLayout())[0]
    plain = b.render([cam])[0]
    # A white texture: the box is its red part colour, as without textures.
    red = plain.rgb[plain.mask].astype(float).mean(axis=0)
    assert red[0] > red[1] + 40 and red[0] > red[2] + 40
    green = np.zeros((PART_TEXTURE_PX, PART_TEXTURE_PX, 3), np.uint8)
    green[..., 1] = 200
    b.set_part_textures([green])
    painted = b.render([cam])[0]
    assert np.array_equal(plain.mask, painted.mask)
    g = painted.rgb[plain.mask].astype(float).mean(axis=0)
    assert g[1] > g[0] + 40 and g[1] > g[2] + 40
    # A striped texture makes the part's pixels vary, not one shade.
    stripes = np.zeros_like(green)
    stripes[:, ::8] = 255
    stripes[:, 1::8] = 255
    b.set_part_textures([stripes])
    striped = b.render([cam])[0]
    assert striped.rgb[plain.mask].astype(float).std(axis=0).max() > 30
    b.set_part_textures([None])
    again = b.render([cam])[0]
    assert np.abs(again.rgb.astype(int) - plain.rgb.astype(int)).mean() < 1.0
    with pytest.raises(InputError, match="one per part"):
        b.set_part_textures([green, green])
    with pytest.raises(InputError, match="'body'.*uint8"):
        b.set_part_textures([green.astype(np.float32)])
    b.close()
    # Without part_textures the call names the setting.
    backend = MujocoPandaBackend(depth_noise={"enabled": False})
    backend.reset(box_scene(), seed=3)
    with pytest.raises(InputError, match="part_textures=True"):
        backend.set_part_textures([green])
    backend.close()
    # Texture coordinates: square texels, the part's longest side maps to [0, 1].
    uv = part_texcoords(box_object().vertices_obj)
    assert uv.min() == pytest.approx(0.0) and uv.max() == pytest.approx(1.0)
    # The draws: seeded, the right shape, some plain parts.
    a = random_textures(8, np.random.default_rng(4))
    assert all(x is None or x.shape == (64, 64, 3) for x in a)
    b_again = random_textures(8, np.random.default_rng(4))
    assert [x is None for x in a] == [x is None for x in b_again]
    kinds = {random_texture(32, np.random.default_rng(s)).std() > 5 for s in range(20)}
    assert kinds == {True}


def test_saturated_finger_servo_settles_without_chatter(backend: MujocoPandaBackend) -> None:
    """A finger servo pushing at its force limit (the fingers driven from closed to fully open,
    into their stops) comes to rest: no step-to-step flip of its force between the limits.

    On MuJoCo 4.2 the servo's damping on the width tendon was integrated explicitly (the
    tendon spans two sibling joints): the force flipped sign every step and the fingers
    stopped at 66.5 mm of 80. The damping is on the finger joints now (add_panda_fingers)."""
    import mujoco

    backend.reset(box_scene(), seed=0)
    m, d, f = backend._model, backend._data, backend._fingers
    assert m.actuator_biasprm[f.act, 2] == 0.0, "the finger servo's kv is joint damping"
    pairs = [{int(m.eq_obj1id[i]), int(m.eq_obj2id[i])} for i in range(m.neq)]
    fingers = {m.joint(n).id for n in ("panda_finger_joint1", "panda_finger_joint2")}
    assert pairs.count(fingers) == 1, "one mimic equality on the fingers"
    d.qpos[f.qadr] = 0.0
    d.qvel[:] = 0.0
    f.command_width(d, 0.08)
    forces, widths = [], []
    for _ in range(500):  # 1 s
        mujoco.mj_step(m, d)
        forces.append(float(d.actuator_force[f.act]))
        widths.append(f.width_m(d))
    tail = np.array(forces[-50:])
    assert abs(widths[-1] - 0.08) < 1e-3, widths[-1]
    assert np.all(np.abs(np.diff(tail)) < 1.0), tail[:6]
    assert np.all(np.diff(widths) > -1e-4), "the opening never backs off on its way out"
