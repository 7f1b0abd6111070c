"""A hand mounted from its description in every engine (issue 10, items 3 and 7).

The BarrettHand closes on a box placed between its fingers and lifts it in every registered
backend; in PyBullet (which ignores ``<mimic>``) its followers track their leaders, the IK
targets its root link, and the Franka Hand from its description behaves as panda.urdf's own.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from test_backend_contract import (
    BACKENDS,
    LAYOUT,
    NO_NOISE,
    PROTOCOL,
    R_TOP_DOWN,
    _factory,
    box_object,
    box_scene,
    top_down_grasp,
)

from taskgrasp_core.errors import SimulationError
from taskgrasp_core.geometry import make_pose, rotation_angle_rad, transform_points
from taskgrasp_core.hands import load_hand
from taskgrasp_core.types import ExecutionResult, Grasp, GripperSpec, ObjectModel, SceneSpec
from taskgrasp_plugins.grippers.eigengrasp import HANDS_DIR
from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec
from taskgrasp_plugins.simulators.common import HOME_Q

BARRETT = HANDS_DIR / "barrett" / "hand.yaml"
# A 4 x 5 x 8 cm box: the fingers close across its 4 cm side, the palm (4.1 cm behind the TCP)
# stays above its top with the TCP 5 cm above the floor.
HAND_BOX_M = (0.04, 0.05, 0.08)
TCP_HEIGHT_M = 0.05
# Spread joint at 0 (F1 and F2 side by side, opposite F3); pre-shape half way up the closing
# eigengrasp's range, fingertips clear of the box and above the tray floor.
PRESHAPE = (-1.13, 0.0)


def barrett() -> GripperSpec:
    return load_hand(BARRETT)


def replace_hand(scene: SceneSpec, hand: GripperSpec | None) -> SceneSpec:
    return replace(scene, hand=hand)


def hand_box() -> ObjectModel:
    """The contract suite's box (same mass and friction), resized to ``HAND_BOX_M``."""
    import test_backend_contract as contract

    saved = contract.BOX_SIZE_M
    contract.BOX_SIZE_M = HAND_BOX_M
    try:
        return box_object()
    finally:
        contract.BOX_SIZE_M = saved


def hand_grasp(
    spec: GripperSpec, T_world_obj: np.ndarray, preshape: tuple[float, float] = PRESHAPE
) -> Grasp:
    """Top-down over the box centre, closing across its x side, from ``preshape``."""
    p = transform_points(T_world_obj, np.zeros((1, 3)))[0]
    p[2] = LAYOUT.support_z_m + TCP_HEIGHT_M
    pre = np.array(preshape)
    closed = np.array([PRESHAPE[0], spec.amplitude_range[spec.close_eigengrasp, 1]])
    empty = np.zeros((0, 3))
    return Grasp(
        T_world_gripper=make_pose(T_world_obj[:3, :3] @ R_TOP_DOWN, p),
        amplitudes=closed,
        joint_positions=spec.posture(closed),
        contacts_world=empty,
        contact_normals_world=empty,
        finger_directions_world=empty,
        pregrasp_amplitudes=pre,
        pregrasp_joint_positions=spec.posture(pre),
    )


@pytest.fixture
def make_backend() -> Iterator[Callable[..., Any]]:
    made: list[Any] = []

    def make(name: str) -> Any:
        b = _factory(name)(depth_noise=NO_NOISE)
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


@functools.cache
def barrett_on_the_box(backend_name: str) -> ExecutionResult:
    """The hand-made Barrett grasp executed once per engine (shared by the tests below)."""
    spec = barrett()
    b = _factory(backend_name)(depth_noise=NO_NOISE)
    try:
        T = b.reset(replace_hand(box_scene(obj=hand_box()), spec), seed=0).T_world_obj
        return b.execute(hand_grasp(spec, T), spec, PROTOCOL)
    finally:
        b.close()


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_barrett_closes_on_a_box_and_lifts_it(backend_name: str) -> None:
    res = barrett_on_the_box(backend_name)
    assert not res.failed, res.reason
    assert res.stable, res.reason
    assert res.final_height_m > PROTOCOL.success_min_raise_m


def test_barrett_touches_both_sides_at_the_close_in_pybullet() -> None:
    """At the end of the close, contacts lie on both x faces of the 4 cm box. (MuJoCo's
    servos reach the box only after its 1 s close, so it reports no contacts then.)"""
    res = barrett_on_the_box("pybullet")
    c = res.finger_contacts_obj
    assert len(c) >= 2, res.reason
    half = HAND_BOX_M[0] / 2
    assert c[:, 0].min() < -half + 3e-3 and c[:, 0].max() > half - 3e-3, c


@pytest.mark.slow
def test_barrett_misses_a_box_beside_it_in_pybullet(make_backend: Callable[..., Any]) -> None:
    """The same grasp 12 cm beside the box closes on air: nothing is lifted."""
    spec = barrett()
    b = make_backend("pybullet")
    T = b.reset(replace_hand(box_scene(obj=hand_box()), spec), seed=0).T_world_obj
    beside = T.copy()
    beside[:3, 3] += T[:3, :3] @ np.array([0.12, 0.0, 0.0])
    res = b.execute(hand_grasp(spec, beside), spec, PROTOCOL)
    assert not res.failed, res.reason
    assert not res.stable, res.reason
    assert len(res.finger_contacts_obj) == 0
    assert res.final_height_m < 0.02


def test_pybullet_followers_track_their_leaders(make_backend: Callable[..., Any]) -> None:
    """PyBullet ignores <mimic>: the driver commands each follower from its leader, so the hand
    reaches the posture of the commanded amplitudes (distal = proximal / 3) in free air."""
    spec = barrett()
    b = make_backend("pybullet")
    b.reset(replace_hand(box_scene(obj=hand_box()), spec), seed=0)
    hand = b.robot.hand
    pre = (-0.5, 0.6)  # spread and close away from their limits
    hand.command_preshape(hand_grasp(spec, np.eye(4), pre), spec)
    b._step(int(1.5 / b.timestep_s))  # the arm is parked, the hand free
    q, want = hand.q(), spec.posture(np.array(pre))
    assert np.max(np.abs(q - want)) < 0.02, (q.round(3), want.round(3))
    names = spec.joint_names
    i12, i13 = names.index("bh_j12_joint"), names.index("bh_j13_joint")
    assert q[i13] == pytest.approx(q[i12] / 3, abs=0.01)


def test_pybullet_ik_chain_targets_the_hand_root_link(make_backend: Callable[..., Any]) -> None:
    """After a reset with the Barrett, hand_pose is its root link (the palm) on the flange,
    and the numpy chain agrees with PyBullet's link frame to 0.1 mm."""
    spec = barrett()
    b = make_backend("pybullet")
    b.reset(replace_hand(box_scene(obj=hand_box()), spec), seed=0)
    robot = b.robot
    rng = np.random.default_rng(3)
    for q in [np.array(HOME_Q), *rng.uniform(-1.0, 1.0, (3, 7))]:
        T = b.hand_pose(q)
        assert robot.chain.fk(q)[:3, 3] == pytest.approx(T[:3, 3], abs=1e-4)
        assert rotation_angle_rad(robot.chain.fk(q)[:3, :3], T[:3, :3]) < 1e-4
    with pytest.raises(SimulationError, match="not a parallel jaw"):
        b.set_gripper_width(0.05)


def test_panda_description_mounts_the_same_hand_in_pybullet(
    make_backend: Callable[..., Any],
) -> None:
    """The Franka Hand mounted from its description: the same hand frame as panda.urdf's own,
    and the contract's top-down grasp is held to the same height (within 2 mm)."""
    own, described = make_backend("pybullet"), make_backend("pybullet")
    spec = panda_gripper_spec()
    results = []
    for b, hand in ((own, None), (described, spec)):
        scene = replace_hand(box_scene(), hand)
        T = b.reset(scene, seed=0).T_world_obj
        results.append(b.execute(top_down_grasp(T), spec, PROTOCOL))
    for q in (np.array(HOME_Q), np.array(HOME_Q) + 0.3):
        A, B = own.hand_pose(q), described.hand_pose(q)
        assert A[:3, 3] == pytest.approx(B[:3, 3], abs=1e-6)
        assert rotation_angle_rad(A[:3, :3], B[:3, :3]) < 1e-6
    a, d = results
    assert a.stable and d.stable, (a.reason, d.reason)
    assert abs(a.final_height_m - d.final_height_m) < 2e-3
