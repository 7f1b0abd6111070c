"""The engine-agnostic execution core (``execution.py``, ``scene.py``, ``rendering.py``) and
what both backends must share through it: environment, settings checks, determinism.

Backends come from the plugin registry, as in the contract suite; the box scene is the
contract suite's.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from test_backend_contract import (
    BACKENDS,
    LAYOUT,
    NO_NOISE,
    PROTOCOL,
    _factory,
    box_scene,
    top_down_grasp,
)

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.types import SceneLayout
from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec
from taskgrasp_plugins.simulators.execution import (
    IK_RESTART_SEED,
    LEFT_SCENE_DROP_M,
    ik_starts,
    left_scene_reason,
    runaway_reason,
)
from taskgrasp_plugins.simulators.scene import TABLE_RGBA, TRAY_RGBA, environment_boxes


@pytest.fixture
def make() -> Iterator[Callable[..., Any]]:
    made: list[Any] = []

    def _make(name: str, **settings: Any) -> Any:
        settings.setdefault("depth_noise", NO_NOISE)
        b = _factory(name)(**settings)
        made.append(b)
        return b

    yield _make
    for b in made:
        b.close()


# ------------------------------------------------------------------------------------------
# scene.py: one table and tray
# ------------------------------------------------------------------------------------------


def test_environment_boxes_by_hand() -> None:
    """Table top at table_top_z_m; floor top at the support, reaching >= 6 cm down into the
    table; walls standing on the table up to tray_wall_height_m, inside the footprint."""
    layout = SceneLayout(table_top_z_m=0.1)
    boxes = {b.name: b for b in environment_boxes(layout)}
    assert list(boxes) == [
        "table",
        "tray_floor",
        "tray_wall_xp",
        "tray_wall_xn",
        "tray_wall_yp",
        "tray_wall_yn",
    ]
    top = lambda b: b.center_world_m[2] + b.half_extents_m[2]  # noqa: E731
    bottom = lambda b: b.center_world_m[2] - b.half_extents_m[2]  # noqa: E731
    assert top(boxes["table"]) == pytest.approx(0.1)
    assert bottom(boxes["table"]) == pytest.approx(0.05)
    assert top(boxes["tray_floor"]) == pytest.approx(layout.support_z_m)
    assert bottom(boxes["tray_floor"]) == pytest.approx(0.11 - 0.06)
    for name in ("tray_wall_xp", "tray_wall_xn", "tray_wall_yp", "tray_wall_yn"):
        assert bottom(boxes[name]) == pytest.approx(0.1)
        assert top(boxes[name]) == pytest.approx(0.13)
        assert boxes[name].rgba == TRAY_RGBA
    # +x wall: its outer face on the footprint's edge (0.5 + 0.25).
    xp = boxes["tray_wall_xp"]
    assert xp.center_world_m[0] + xp.half_extents_m[0] == pytest.approx(0.75)
    assert boxes["table"].rgba == TABLE_RGBA


def test_both_engines_build_the_same_table_and_tray(make: Callable[..., Any]) -> None:
    """The compiled MuJoCo geoms and the PyBullet static body carry exactly the boxes and
    colours of environment_boxes (before this, PyBullet's floor started at the table top and
    both engines had their own colours)."""
    boxes = environment_boxes(LAYOUT)
    mj = make("mujoco")
    mj.reset(box_scene(), seed=0)
    for box in boxes:
        g = mj._model.geom(box.name)
        np.testing.assert_allclose(g.pos, box.center_world_m, atol=1e-9)
        np.testing.assert_allclose(g.size, box.half_extents_m, atol=1e-9)
        np.testing.assert_allclose(g.rgba, box.rgba, atol=1e-6)
    pb = make("pybullet")
    pb.reset(box_scene(), seed=0)
    shapes = pb.pb.call("getVisualShapeData", pb._static)
    assert len(shapes) == len(boxes)
    for shape, box in zip(shapes, boxes, strict=True):
        np.testing.assert_allclose(shape[3], 2 * np.array(box.half_extents_m), atol=1e-6)
        np.testing.assert_allclose(shape[5], box.center_world_m, atol=1e-6)
        np.testing.assert_allclose(shape[7], box.rgba, atol=1e-6)


# ------------------------------------------------------------------------------------------
# execution.py: settings, IK restarts, divergence
# ------------------------------------------------------------------------------------------

BAD_SETTINGS = [
    ("timestep_s", 0.0),
    ("path_step_m", -0.001),
    ("ik_restarts", 0),
    ("ik_damping", 0.0),
    ("znear_m", 10.0),
    ("park_q", [0.0] * 6),
    ("grip_force_n", -5.0),
    ("settle_time_s", -1.0),
    ("depth_noise", {"bogus": 1}),
]


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.parametrize(("key", "value"), BAD_SETTINGS)
def test_shared_settings_are_checked_the_same_in_every_engine(
    backend_name: str, key: str, value: Any
) -> None:
    """One check for the shared keys: a bad value is a ConfigError naming ``sim.<key>``."""
    with pytest.raises(ConfigError, match=rf"sim\.{key}"):
        _factory(backend_name)(**{key: value})


def test_ik_starts_preferred_first_then_seeded_random() -> None:
    """Preferred starts in order, each computed only when reached; the random ones are the
    same on every call (fixed seed) and within the limits."""
    lo, hi = -np.ones(3), np.ones(3)
    calls: list[int] = []

    def pref(k: int) -> Callable[[], np.ndarray]:
        return lambda: (calls.append(k), np.full(3, 5.0 + k))[1]

    gen = ik_starts([pref(0), pref(1)], 5, lo, hi)
    first = next(gen)
    assert calls == [0] and np.all(first == 5.0)
    rest = list(gen)
    assert calls == [0, 1] and np.all(rest[0] == 6.0) and len(rest) == 4
    expected = np.random.default_rng(IK_RESTART_SEED).uniform(lo, hi, size=(3, 3))
    np.testing.assert_array_equal(np.array(rest[1:]), expected)
    assert len(list(ik_starts([pref(0)], 0, lo, hi))) == 0


def test_left_scene_and_runaway_rules_by_hand() -> None:
    layout = SceneLayout(table_top_z_m=0.2)
    assert left_scene_reason(0.2 - LEFT_SCENE_DROP_M + 1e-6, layout, 0.0) == ""
    why = left_scene_reason(0.2 - LEFT_SCENE_DROP_M - 1e-6, layout, 1.5)
    assert why.startswith("object left the scene") and "t = 1.500 s" in why
    assert left_scene_reason(float("nan"), layout, 0.0).startswith("object left the scene")
    assert runaway_reason((3.0, 4.0, 0.0), 1.0) == ""
    assert "flew to 5.1 m" in runaway_reason((3.0, 4.0, 1.0), 1.0)
    assert "speed 51 m/s" in runaway_reason((0.0, 0.0, 0.0), 51.0)


# ------------------------------------------------------------------------------------------
# determinism: same seed, same result, in each engine
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_same_seed_gives_the_same_views_and_result(
    make: Callable[..., Any], backend_name: str
) -> None:
    """Two backends reset with seed 3 render bit-identical noisy depth and execute the same
    grasp to the same verdict and height; another seed gives other noise."""
    cams = CameraRig(width_px=160, height_px=90).cameras(LAYOUT)
    runs = []
    for seed in (3, 3, 4):
        b = make(backend_name, depth_noise={})
        T = b.reset(box_scene(), seed=seed).T_world_obj
        views = b.render(cams)
        res = b.execute(top_down_grasp(T), panda_gripper_spec(), PROTOCOL)
        runs.append((T, views, res))
    (T1, v1, r1), (T2, v2, r2), (_, v3, _) = runs
    np.testing.assert_array_equal(T1, T2)
    for a, c in zip(v1, v2, strict=True):
        np.testing.assert_array_equal(a.depth_m, c.depth_m)
    assert any(not np.array_equal(a.depth_m, c.depth_m) for a, c in zip(v1, v3, strict=True))
    assert (r1.stable, r1.reason, r1.final_height_m) == (r2.stable, r2.reason, r2.final_height_m)
    np.testing.assert_array_equal(r1.finger_contacts_obj, r2.finger_contacts_obj)
