"""One contract suite for every simulator backend (STYLE.md, convention 8).

Each backend is discovered through its plugin hook module and must pass the same tests on a
synthetic 3 x 12 x 4 cm box made here; cross-engine tests compare the two physics engines
directly (kinematics, rendered depth, resting pose), so a disagreement names both numbers.
A backend whose module does not exist yet is skipped with the reason.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import UnreachableError
from taskgrasp_core.geometry import (
    invert,
    make_pose,
    rot_z,
    rotation_angle_rad,
    transform_points,
)
from taskgrasp_core.protocols import SimulatorBackend
from taskgrasp_core.types import (
    ExecutionProtocol,
    Grasp,
    ObjectModel,
    SceneLayout,
    SceneSpec,
)
from taskgrasp_plugins.grippers.panda_spec import panda_grasp, panda_gripper_spec
from taskgrasp_plugins.simulators.common import ARM_LOWER, ARM_UPPER, HOME_Q

BACKENDS: dict[str, tuple[str, str]] = {
    "pybullet": ("taskgrasp_plugins.simulators.pybullet_panda", "PybulletPandaBackend"),
    "mujoco": ("taskgrasp_plugins.simulators.mujoco_panda", "MujocoPandaBackend"),
}
CONF_SIM = Path(__file__).resolve().parents[2] / "conf" / "sim"
BOX_SIZE_M = (0.03, 0.12, 0.04)
BOX_MASS_KG = 0.15
LAYOUT = SceneLayout()
# Ideal depth: the tests compare geometry, the noise model has its own tests.
NO_NOISE = {"enabled": False}
# A shorter hold than the paper's 10 s keeps the suite fast; slipping shows within 2 s.
PROTOCOL = ExecutionProtocol(hold_time_s=2.0)
# TCP axes for a top-down grasp: approach (z) down, closing axis (y) along world x.
R_TOP_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def _factory(name: str) -> Callable[..., Any]:
    """The backend class registered by the plugin module's hook, or skip if it is missing."""
    module_name, _ = BACKENDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name == module_name:
            pytest.skip(f"{module_name} does not exist yet (backend {name!r} not written)")
        raise
    registered = module.taskgrasp_register_simulators()
    assert name in registered, f"{module_name} registers {sorted(registered)}, not {name!r}"
    return registered[name]


def box_object(mu: float = 0.8) -> ObjectModel:
    """A 3 x 12 x 4 cm, 0.15 kg box; origin at the bottom face's centre, one hull, one part."""
    sx, sy, sz = BOX_SIZE_M
    V = np.array([[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (0, sz)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    centre = V.mean(axis=0)
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            n = np.cross(V[tri[1]] - V[tri[0]], V[tri[2]] - V[tri[0]])
            faces.append(tri if n @ (V[tri[0]] - centre) > 0 else (tri[0], tri[2], tri[1]))
    inertia = BOX_MASS_KG / 12 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    return ObjectModel(
        class_name="box",
        instance="contract",
        vertices_obj=V,
        faces=np.array(faces),
        part_names=("body",),
        face_parts=np.zeros(len(faces), dtype=np.int64),
        keypoint_names=("end_a", "end_b"),
        keypoints_obj=np.array([[0.0, -sy / 2, sz / 2], [0.0, sy / 2, sz / 2]]),
        keypoint_links=((0, 1),),
        collision_hulls=(V.copy(),),
        hull_friction=np.array([mu]),
        mass_kg=BOX_MASS_KG,
        com_obj=np.array([0.0, 0.0, sz / 2]),
        inertia_obj=inertia,
        part_rgba=np.array([[0.8, 0.2, 0.2, 1.0]]),
    )


def box_scene(yaw_rad: float = 0.3, obj: ObjectModel | None = None) -> SceneSpec:
    """The box 1 mm above the tray floor at the tray centre, turned ``yaw_rad`` about z."""
    x, y = LAYOUT.tray_center_xy_m
    T = make_pose(rot_z(yaw_rad), (x, y, LAYOUT.support_z_m + 0.001))
    return SceneSpec(LAYOUT, obj or box_object(), T)


def box_sdf_m(points_obj: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points in the box frame to the box surface."""
    half = np.array(BOX_SIZE_M) / 2
    q = np.abs(points_obj - (0.0, 0.0, half[2])) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def top_down_grasp(T_world_obj: np.ndarray, offset_obj: tuple[float, float] = (0.0, 0.0)) -> Grasp:
    """TCP 2.5 cm above the floor, closing across the box's 3 cm side (its x axis)."""
    p = transform_points(T_world_obj, np.array([[offset_obj[0], offset_obj[1], 0.0]]))[0]
    p[2] = LAYOUT.support_z_m + 0.025
    R = T_world_obj[:3, :3] @ R_TOP_DOWN
    empty = np.zeros((0, 3))
    return panda_grasp(make_pose(R, p), BOX_SIZE_M[0], empty, empty, empty)


@pytest.fixture(params=sorted(BACKENDS))
def backend_name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def make_backend() -> Iterator[Callable[..., SimulatorBackend]]:
    """Build backends by name (skipping missing ones); every one is closed afterwards."""
    made: list[SimulatorBackend] = []

    def make(name: str, **settings: Any) -> SimulatorBackend:
        settings.setdefault("depth_noise", NO_NOISE)
        b = _factory(name)(**settings)
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


@pytest.fixture(scope="module")
def settled() -> Iterator[dict[str, tuple[SimulatorBackend, np.ndarray]]]:
    """Both backends with the box settled (shared by the read-only tests), by name."""
    out: dict[str, tuple[SimulatorBackend, np.ndarray]] = {}
    for name in sorted(BACKENDS):
        try:
            module = importlib.import_module(BACKENDS[name][0])
        except ModuleNotFoundError:
            continue
        b = module.taskgrasp_register_simulators()[name](depth_noise=NO_NOISE)
        state = b.reset(box_scene(), seed=0)
        out[name] = (b, state.T_world_obj)
    yield out
    for b, _ in out.values():
        b.close()


def _need(settled: dict[str, Any], *names: str) -> None:
    for n in names:
        if n not in settled:
            pytest.skip(f"{BACKENDS[n][0]} does not exist yet (backend {n!r} not written)")


# ------------------------------------------------------------------------------------------
# registration and configuration
# ------------------------------------------------------------------------------------------


def test_backend_satisfies_protocol_and_config(backend_name: str) -> None:
    """The hook registers a factory whose yaml keys are exactly its keyword arguments."""
    factory = _factory(backend_name)
    assert getattr(factory, "name", None) == backend_name
    params = inspect.signature(factory).parameters
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params.values())
    assert all(p.default is not inspect.Parameter.empty for p in params.values())
    path = CONF_SIM / f"{backend_name}.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not written yet")
    conf = yaml.safe_load(path.read_text())
    assert conf.pop("name") == backend_name
    assert set(conf) == set(params), f"yaml-only {set(conf) - set(params)}, " + (
        f"signature-only {set(params) - set(conf)}"
    )
    b = factory(**conf)
    try:
        assert isinstance(b, SimulatorBackend)
    finally:
        b.close()


# ------------------------------------------------------------------------------------------
# kinematics, rendering, placement (cross-engine)
# ------------------------------------------------------------------------------------------


def test_forward_kinematics_agree_between_engines(
    make_backend: Callable[..., SimulatorBackend],
) -> None:
    """Same joint angles give the same T_world_hand within 1 mm and 0.5 deg."""
    pb, mj = make_backend("pybullet"), make_backend("mujoco")
    rng = np.random.default_rng(7)
    configs = [np.array(HOME_Q)] + [rng.uniform(ARM_LOWER, ARM_UPPER) for _ in range(5)]
    for q in configs:
        A, B = pb.hand_pose(q), mj.hand_pose(q)
        assert np.linalg.norm(A[:3, 3] - B[:3, 3]) < 1e-3, q
        assert math.degrees(rotation_angle_rad(A, B)) < 0.5, q
    # HOME_Q is documented as "hand above the tray, pointing down".
    T_home = pb.hand_pose(HOME_Q)
    assert T_home[2, 2] < -0.99 and 0.3 < T_home[0, 3] < 0.6


def test_rendered_depth_lies_on_the_box(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], backend_name: str
) -> None:
    """Back-projected object pixels lie on the box surface (noise off) in every rig view."""
    _need(settled, backend_name)
    b, _ = settled[backend_name]
    T_world_obj = b.object_pose()
    views = b.render(CameraRig().cameras(LAYOUT))
    assert len(views) == 4
    for v in views:
        k = v.camera.intrinsics
        rows, cols = np.nonzero(v.mask & (v.depth_m > 0))
        assert len(rows) > 1000, f"{v.camera.name}: only {len(rows)} object pixels"
        d = v.depth_m[rows, cols]
        p_cam = np.stack([(cols - k.cx_px) / k.fx_px * d, (rows - k.cy_px) / k.fy_px * d, d], 1)
        p_obj = transform_points(invert(T_world_obj) @ v.camera.T_world_cam, p_cam)
        err = np.abs(box_sdf_m(p_obj))
        assert np.percentile(err, 95) < 2e-3, f"{v.camera.name}: p95 {err.max() * 1e3:.2f} mm"
        # The tray floor around the box is seen too, at its height.
        floor = (~v.mask) & (v.depth_m > 0)
        assert floor.sum() > 1000


def test_rendered_depth_agrees_between_engines(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]],
) -> None:
    """The two engines' depth images of the settled box agree on the object's pixels."""
    _need(settled, "pybullet", "mujoco")
    cams = CameraRig(width_px=320, height_px=180).cameras(LAYOUT)
    pb_views = settled["pybullet"][0].render(cams)
    mj_views = settled["mujoco"][0].render(cams)
    for a, c in zip(pb_views, mj_views, strict=True):
        both = a.mask & c.mask & (a.depth_m > 0) & (c.depth_m > 0)
        iou = both.sum() / max(1, (a.mask | c.mask).sum())
        assert iou > 0.85, f"{a.camera.name}: mask IoU {iou:.2f}"
        diff = np.abs(a.depth_m - c.depth_m)[both]
        assert np.median(diff) < 3e-3, f"{a.camera.name}: median {np.median(diff) * 1e3:.1f} mm"


def test_box_settles_at_the_same_pose(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]],
) -> None:
    """Each engine rests the box on the tray floor; both within a few mm of each other."""
    _need(settled, "pybullet", "mujoco")
    poses = {n: T for n, (_, T) in settled.items()}
    for name, T in poses.items():
        bottom_z = transform_points(T, box_object().collision_hulls[0])[:, 2].min()
        assert abs(bottom_z - LAYOUT.support_z_m) < 2e-3, f"{name}: bottom at {bottom_z:.4f}"
        assert T[2, 2] > 0.999, f"{name}: box tipped"
    A, B = poses["pybullet"], poses["mujoco"]
    assert np.linalg.norm(A[:3, 3] - B[:3, 3]) < 3e-3
    assert math.degrees(rotation_angle_rad(A, B)) < 1.0


def test_keypoints_follow_the_object(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], backend_name: str
) -> None:
    _need(settled, backend_name)
    b, _ = settled[backend_name]
    kp = b.keypoints_world()
    assert kp.names == ("end_a", "end_b")
    expected = transform_points(b.object_pose(), box_object().keypoints_obj)
    np.testing.assert_allclose(kp.positions_world, expected, atol=1e-9)
    assert abs(np.linalg.norm(kp.positions_world[1] - kp.positions_world[0]) - 0.12) < 1e-6


# ------------------------------------------------------------------------------------------
# gripper and execution
# ------------------------------------------------------------------------------------------


def test_gripper_width_control(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """A commanded opening is reached within 2 mm (fingers free, arm parked)."""
    b = make_backend(backend_name)
    if not hasattr(b, "set_gripper_width"):
        pytest.skip(f"{backend_name} has no set_gripper_width(width_m, settle_s) -> float")
    b.reset(box_scene(), seed=0)
    for width in (0.08, 0.05, 0.02, 0.0):
        measured = b.set_gripper_width(width)
        assert abs(measured - width) < 2e-3, (width, measured)


def test_good_grasp_is_stable_and_touches_both_sides(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """Top-down across the 3 cm side: held, raised ~10 cm, contacts on both x faces."""
    b = make_backend(backend_name)
    T = b.reset(box_scene(), seed=0).T_world_obj
    res = b.execute(top_down_grasp(T), panda_gripper_spec(), PROTOCOL)
    assert not res.failed, res.reason
    assert res.stable, res.reason
    assert res.final_height_m > PROTOCOL.success_min_raise_m
    c = res.finger_contacts_obj
    assert len(c) >= 2
    # The pads close on the box's x faces: the contacts span its 3 cm width (the closing
    # width the gripper reached), within the engines' contact margins.
    assert c[:, 0].min() < -0.013 and c[:, 0].max() > 0.013
    assert abs((c[:, 0].max() - c[:, 0].min()) - BOX_SIZE_M[0]) < 4e-3
    assert {"approach", "close", "lift", "hold"} <= set(res.phase_times_s)
    assert abs(res.phase_times_s["hold"] - PROTOCOL.hold_time_s) < 0.05


def test_closing_on_air_is_not_stable(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """The same grasp 6 cm beside the box (along its thin axis) closes on nothing."""
    b = make_backend(backend_name)
    T = b.reset(box_scene(), seed=0).T_world_obj
    res = b.execute(top_down_grasp(T, offset_obj=(0.06, 0.0)), panda_gripper_spec(), PROTOCOL)
    assert not res.failed, res.reason
    assert not res.stable, res.reason
    assert len(res.finger_contacts_obj) == 0
    assert res.final_height_m < 0.02


def test_out_of_reach_and_sunk_objects_raise(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    b = make_backend(backend_name)
    far = box_scene()
    far = SceneSpec(LAYOUT, far.object, make_pose(t=(0.95, 0.0, LAYOUT.support_z_m + 0.001)))
    with pytest.raises(UnreachableError, match="reach"):
        b.reset(far, seed=0)
    sunk = SceneSpec(LAYOUT, far.object, make_pose(t=(0.5, 0.0, LAYOUT.support_z_m - 0.02)))
    with pytest.raises(UnreachableError, match="below"):
        b.reset(sunk, seed=0)


def test_unreachable_grasp_fails_with_reason(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """A grasp pose beyond the arm's reach ends as failed/unreachable, not an exception."""
    b = make_backend(backend_name)
    b.reset(box_scene(), seed=0)
    g = top_down_grasp(make_pose(t=(1.2, 0.0, 0.0)))
    res = b.execute(g, panda_gripper_spec(), PROTOCOL)
    assert res.failed and not res.stable
    assert res.reason.startswith("unreachable"), res.reason


def test_diverging_simulation_fails_with_reason(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """A feather-light box squeezed with 1e8 N at 20 Hz steps blows up: failed, not raised."""
    b = make_backend(backend_name, timestep_s=0.05)
    light = replace(
        box_object(), mass_kg=1e-6, inertia_obj=box_object().inertia_obj * (1e-6 / BOX_MASS_KG)
    )
    T = b.reset(box_scene(obj=light), seed=0).T_world_obj
    res = b.execute(top_down_grasp(T), replace(panda_gripper_spec(), max_force_n=1e8), PROTOCOL)
    assert res.failed and not res.stable, res.reason
    assert res.reason.startswith("diverged"), res.reason
