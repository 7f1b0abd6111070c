"""One contract suite for every simulator backend (STYLE.md, convention 8).

The list of backends is the plugin registry's (every ``simulators`` plugin of the
``taskgrasp`` entry-point group); each must pass the same tests on a synthetic 3 x 12 x 4 cm
box made here; cross-engine tests compare every pair of registered engines directly
(kinematics, rendered depth, resting pose), so a disagreement names both numbers. A registered
backend whose module is missing fails the suite (``test_every_registered_plugin_imports``).
"""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from plugin_params import check_plugins_import, registry_and_failures

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import PluginError, SimulationError, UnreachableError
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

REGISTRY, _ = registry_and_failures()
BACKENDS: list[str] = REGISTRY.names("simulators")
PAIRS: list[tuple[str, str]] = list(itertools.combinations(BACKENDS, 2))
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
    """The backend class the registry holds under ``name``."""
    return REGISTRY.factory("simulators", name, "sim.name")


def test_every_registered_plugin_imports() -> None:
    """A registered plugin whose module is missing or broken fails here (it is not skipped)."""
    check_plugins_import()
    assert {"mujoco", "pybullet"} <= set(BACKENDS), BACKENDS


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


@pytest.fixture(params=BACKENDS)
def backend_name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def make_backend() -> Iterator[Callable[..., SimulatorBackend]]:
    """Build backends by name; every one is closed afterwards."""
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
    """Every registered backend with the box settled (shared by the read-only tests)."""
    out: dict[str, tuple[SimulatorBackend, np.ndarray]] = {}
    for name in BACKENDS:
        b = _factory(name)(depth_noise=NO_NOISE)
        state = b.reset(box_scene(), seed=0)
        out[name] = (b, state.T_world_obj)
    yield out
    for b, _ in out.values():
        b.close()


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


@pytest.mark.parametrize(("name_a", "name_b"), PAIRS)
def test_forward_kinematics_agree_between_engines(
    make_backend: Callable[..., SimulatorBackend], name_a: str, name_b: str
) -> None:
    """Same joint angles give the same T_world_hand within 1 mm and 0.5 deg."""
    a, b = make_backend(name_a), make_backend(name_b)
    rng = np.random.default_rng(7)
    configs = [np.array(HOME_Q)] + [rng.uniform(ARM_LOWER, ARM_UPPER) for _ in range(5)]
    for q in configs:
        A, B = a.hand_pose(q), b.hand_pose(q)
        assert np.linalg.norm(A[:3, 3] - B[:3, 3]) < 1e-3, q
        assert math.degrees(rotation_angle_rad(A, B)) < 0.5, q
    # HOME_Q is documented as "hand above the tray, pointing down".
    for backend in (a, b):
        T_home = backend.hand_pose(HOME_Q)
        assert T_home[2, 2] < -0.99 and 0.3 < T_home[0, 3] < 0.6


def test_rendered_depth_lies_on_the_box(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], backend_name: str
) -> None:
    """Back-projected object pixels lie on the box surface (noise off) in every rig view."""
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


@pytest.mark.parametrize(("name_a", "name_b"), PAIRS)
def test_rendered_depth_agrees_between_engines(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], name_a: str, name_b: str
) -> None:
    """Two engines' depth images of the settled box agree on the object's pixels."""
    cams = CameraRig(width_px=320, height_px=180).cameras(LAYOUT)
    a_views = settled[name_a][0].render(cams)
    b_views = settled[name_b][0].render(cams)
    for a, c in zip(a_views, b_views, strict=True):
        both = a.mask & c.mask & (a.depth_m > 0) & (c.depth_m > 0)
        iou = both.sum() / max(1, (a.mask | c.mask).sum())
        assert iou > 0.85, f"{a.camera.name}: mask IoU {iou:.2f}"
        diff = np.abs(a.depth_m - c.depth_m)[both]
        assert np.median(diff) < 3e-3, f"{a.camera.name}: median {np.median(diff) * 1e3:.1f} mm"


@pytest.mark.parametrize(("name_a", "name_b"), PAIRS)
def test_box_settles_at_the_same_pose(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], name_a: str, name_b: str
) -> None:
    """Each engine rests the box on the tray floor; both within a few mm of each other."""
    poses = {n: settled[n][1] for n in (name_a, name_b)}
    for name, T in poses.items():
        bottom_z = transform_points(T, box_object().collision_hulls[0])[:, 2].min()
        assert abs(bottom_z - LAYOUT.support_z_m) < 2e-3, f"{name}: bottom at {bottom_z:.4f}"
        assert T[2, 2] > 0.999, f"{name}: box tipped"
    A, B = poses[name_a], poses[name_b]
    assert np.linalg.norm(A[:3, 3] - B[:3, 3]) < 3e-3
    assert math.degrees(rotation_angle_rad(A, B)) < 1.0


def test_keypoints_follow_the_object(
    settled: dict[str, tuple[SimulatorBackend, np.ndarray]], backend_name: str
) -> None:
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
    """A feather-light box squeezed with 1e8 N at 20 Hz steps blows up: failed, not raised.

    No settling: at 20 Hz the light box sinks through the tray while settling, which ``reset``
    reports (``test_object_leaving_the_scene_while_settling_raises``); here the blow-up has to
    come from the squeeze.
    """
    b = make_backend(backend_name, timestep_s=0.05, settle_time_s=0.0)
    light = replace(
        box_object(), mass_kg=1e-6, inertia_obj=box_object().inertia_obj * (1e-6 / BOX_MASS_KG)
    )
    T = b.reset(box_scene(obj=light), seed=0).T_world_obj
    res = b.execute(top_down_grasp(T), replace(panda_gripper_spec(), max_force_n=1e8), PROTOCOL)
    assert res.failed and not res.stable, res.reason
    assert res.reason.startswith("diverged"), res.reason


def test_object_leaving_the_scene_while_settling_raises(
    make_backend: Callable[..., SimulatorBackend], backend_name: str
) -> None:
    """A box set down beyond the table's edge falls off it while settling: every engine stops
    with the same clear reason, instead of reporting a scene with no object in view."""
    layout = replace(LAYOUT, table_size_m=(1.6, 0.6))  # table edge at y = 0.3 m
    T = make_pose(np.eye(3), (0.5, 0.4, layout.table_top_z_m + 0.001))
    b = make_backend(backend_name)
    with pytest.raises(SimulationError, match="settling: object left the scene: its centre"):
        b.reset(SceneSpec(layout, box_object(), T), seed=0)


def test_registry_check_fails_for_a_registered_plugin_whose_module_is_missing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The suite's plugin list is the registry's; a registered module that is missing is an
    error naming it, never a skip."""
    from importlib import metadata

    import taskgrasp_core.plugins as plugins

    ghost = metadata.EntryPoint(
        "simulators_ghost", "taskgrasp_plugins.simulators.ghost_engine", "taskgrasp"
    )
    real = plugins._entry_points()
    monkeypatch.setattr(plugins, "_entry_points", lambda: sorted([*real, ghost], key=str))
    with pytest.raises(PluginError, match="simulators_ghost.*ghost_engine"):
        check_plugins_import()
    registry, failures = registry_and_failures()
    assert set(registry.names("simulators")) == set(BACKENDS) and len(failures) == 1
