"""The eigengrasp closing against the support plane (issue 10, item 2): fingers stop where
they meet the table, the hand retreats along its approach when a finger stopped there, and
only a palm (or a link the closing does not move) through the table is a "support" rejection.

A thin bar lying on the table (12 x 2.4 x 1.2 cm, like a spoon's or screwdriver's handle) is
what the BarrettHand could not grasp before: from above, its fingers curl below the table top
before they reach the bar's sides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgrasp_core.geometry import invert, make_pose, rotation_about
from taskgrasp_core.hands import link_poses
from taskgrasp_core.types import Grasp, ScoredGrasp
from taskgrasp_plugins.grippers.eigengrasp import (
    CONE_TOLERANCE,
    EigengraspHand,
    cone_edges,
    cone_imbalance,
    cones_balance,
    hull_lowest_z,
    imbalance,
    retreat_m,
)
from taskgrasp_plugins.grippers.sampling import SeedSampler, palm_frame
from tests.plugins.test_eigengrasp_batch import _box_cloud, _check_agree, _same

BAR = (0.06, 0.012, 0.006)  # half extents: 12 x 2.4 x 1.2 cm, lying on z = 0


@pytest.fixture(scope="module")
def barrett() -> EigengraspHand:
    return EigengraspHand(description="barrett")


@pytest.fixture(scope="module")
def barrett_old() -> EigengraspHand:
    return EigengraspHand(description="barrett", fingers_stop_at_support=False)


def _top_poses(cloud, n: int = 8):
    """Palm poses from above at ``n`` seeds on the bar's top face, 3 palm rotations each."""
    top = np.flatnonzero(cloud.normals_world[:, 2] > 0.99)
    idx = top[np.linspace(0, len(top) - 1, n).astype(int)]
    return np.array(
        [
            palm_frame(cloud.points_world[i], cloud.normals_world[i], math.radians(a))
            @ make_pose(t=(0.0, 0.0, -0.004))
            for i in idx
            for a in (0.0, 60.0, 90.0)
        ]
    )


def _lowest(hand: EigengraspHand, g: Grasp) -> tuple[float, float]:
    """Lowest world z of the closed hand's moving finger links, and of its other links."""
    T_wh = g.T_world_gripper @ invert(hand.spec.T_hand_tcp)
    poses = link_poses(hand.spec, g.joint_positions[None])
    fingers, rest = np.inf, np.inf
    for link, geom in hand.geometry.items():
        z = float(hull_lowest_z(T_wh @ poses[link][0], geom.hull_vertices))
        if link in hand._moving:
            fingers = min(fingers, z)
        else:
            rest = min(rest, z)
    return fingers, rest


def test_fingertips_on_the_support_are_accepted_for_the_barrett_hand(barrett, barrett_old):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    poses = _top_poses(cloud)
    grasps, reasons = barrett.close_many(cloud, poses, 0.0)
    found = [g for g in grasps if g is not None]
    # Two: the other closings rest on the bar's top edges (normals 45 deg up), whose friction
    # cones cannot balance ("no opposition").
    assert len(found) >= 2, reasons
    band = barrett.contact_band_m
    lows = [_lowest(barrett, g) for g in found]
    for g, (fingers, rest) in zip(found, lows, strict=True):
        assert len(g.contacts_world) >= 2
        # Fingers rest on the plane at most 2 tolerances below it; the palm stays above.
        assert fingers >= -2 * barrett.support_tolerance_m - 1e-9
        assert rest >= 0.0
    # The fingertips come down to the table: within the band (plus the retreat's margin).
    assert min(f for f, _ in lows) < band + 0.001
    # Before issue 10 item 2, the same candidates were all rejected at the support.
    _, old = barrett_old.close_many(cloud, poses, 0.0)
    assert set(old) == {"support"}


def test_a_finger_on_the_support_makes_the_hand_retreat_along_its_approach(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    poses = _top_poses(cloud)
    grasps, _ = barrett.close_many(cloud, poses, 0.0)
    backs = []
    for T, g in zip(poses, grasps, strict=True):
        if g is None:
            continue
        d = g.T_world_gripper[:3, 3] - T[:3, 3]
        # Any move is along the approach, backwards (up: the approach points down).
        assert np.linalg.norm(np.cross(d, T[:3, 2])) < 1e-9
        assert float(d @ T[:3, 2]) <= 1e-12
        backs.append(-float(d @ T[:3, 2]))
    assert max(backs) > 0.01  # a few centimetres: the fingers' sweep dips below the TCP
    assert max(backs) <= barrett.max_retreat_m + 1e-12


def test_palm_through_the_table_is_rejected_at_the_support(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    # Straight down over the bar with the palm base 1 cm below the table top: the palm goes
    # through the table, whatever the fingers do.
    down = make_pose(rotation_about((1, 0, 0), math.pi))
    T_hand = down.copy()
    T_hand[:3, 3] = (0.0, 0.2, -0.01)  # beside the bar, clear of the cloud
    T = T_hand @ barrett.spec.T_hand_tcp
    assert barrett.close_on(cloud, T, 0.0) is None
    assert barrett.last_rejection == "support"
    _, reasons = barrett.close_many(cloud, T[None], 0.0)
    assert reasons == ["support"]


def test_batched_closing_equals_close_on_with_fingers_on_the_support(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    poses = _top_poses(cloud, n=5)
    seen = _check_agree(barrett, cloud, poses, support_z_m=0.0)
    assert "" in seen


def test_retreat_is_zero_for_flat_approaches_and_beyond_its_limit():
    low = np.array([-0.03, -0.03, -0.03, 0.01])
    approach_z = np.array([-1.0, -0.1, -1.0, -1.0])
    d = retreat_m(low, approach_z, 0.0, 0.002, max_retreat_m=0.04)
    # 3 cm below the plane, approach straight down: 3 cm + band + margin back.
    assert d[0] == pytest.approx(0.03 + 0.002 + 0.0005)
    assert d[1] == 0.0  # nearly horizontal: a retreat cannot lift the fingers
    d2 = retreat_m(low[2:3], approach_z[2:3], 0.0, 0.002, max_retreat_m=0.02)
    assert d2[0] == 0.0  # beyond the limit: no retreat
    assert d[3] == 0.0  # the sweep stays above the band: none needed


def test_same_seed_same_grasp_on_the_bar(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    sampler = SeedSampler(n_seeds=6, refine_iterations=1, max_rounds=1)

    def score(g: Grasp) -> ScoredGrasp:
        return ScoredGrasp(g, {}, float(len(g.contacts_world)) - float(g.T_world_gripper[2, 3]))

    runs = [
        sampler.generate(cloud, barrett, 0.0, None, score, lambda g: True, np.random.default_rng(3))
        for _ in range(2)
    ]
    a, b = (r.best for r in runs)
    assert a is not None and b is not None
    assert _same(a.grasp, b.grasp)


def test_imbalance_of_pressing_directions_by_hand():
    y, z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    assert imbalance(np.array([y, -y])) == pytest.approx(0.0, abs=1e-12)  # a pinch
    assert imbalance(np.array([-y, -y, y])) == pytest.approx(0.0, abs=1e-12)  # F1, F2 vs F3
    assert imbalance(np.array([-y, -y])) == pytest.approx(1.0)  # two fingers on one side
    # Fingertips pressing down on a top face from both sides, 30 degrees off vertical: the
    # nearest point of the segment is the midpoint, cos 30 from the origin.
    s, c = math.sin(math.radians(30)), math.cos(math.radians(30))
    assert imbalance(np.array([[0, s, -c], [0, -s, -c]])) == pytest.approx(c)
    # Three fingers 120 degrees apart in a plane balance; tilted 40 degrees down they do not:
    # the hull's nearest point is the centre of the triangle, sin 40 below the origin.
    ring = [rotation_about(z, 2 * math.pi * i / 3) @ y for i in range(3)]
    assert imbalance(np.array(ring)) == pytest.approx(0.0, abs=1e-12)
    t = math.radians(40)
    tilted = [math.cos(t) * r - math.sin(t) * z for r in ring]
    assert imbalance(np.array(tilted)) == pytest.approx(math.sin(t))


def test_imbalance_equals_the_nearest_point_of_the_hull_by_least_squares():
    # The triangle's closed form against the hull's distance by non-negative least squares
    # (the cones' solver), on random directions, balanced and not.
    from taskgrasp_plugins.grippers.eigengrasp import _hull_distance

    rng = np.random.default_rng(11)
    for k in (2, 3, 4):
        for _ in range(60):
            d = rng.normal(size=(k, 3)) + rng.normal(size=3) * rng.uniform(0, 2)
            d /= np.linalg.norm(d, axis=1)[:, None]
            assert imbalance(d) == pytest.approx(_hull_distance(d), abs=1e-9)


def test_closings_whose_fingers_do_not_oppose_are_rejected(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    poses = _top_poses(cloud)
    loose = EigengraspHand(description="barrett", max_imbalance=1.0, friction_mu=None)
    grasps, _ = barrett.close_many(cloud, poses, 0.0)
    kept, reasons = loose.close_many(cloud, poses, 0.0)
    for g in grasps:
        if g is not None:
            assert imbalance(g.finger_directions_world) <= barrett.max_imbalance
    pushed = [g for g in kept if g is not None and imbalance(g.finger_directions_world) > 0.5]
    # Without the test some closings only push the bar (fingertips on its top); with it,
    # exactly those candidates are rejected as "no opposition" or find an opposing closing.
    assert pushed
    assert sum(g is not None for g in grasps) <= sum(g is not None for g in kept)


def test_friction_cone_imbalance_by_hand():
    x, y, z = np.eye(3)
    mu = 0.5
    # Each edge is atan(mu) off the inward normal.
    e = cone_edges(np.array([z, y]), mu)
    assert e.shape == (16, 3)
    assert np.linalg.norm(e, axis=1) == pytest.approx(np.ones(16))
    assert e[:8] @ -z == pytest.approx(np.full(8, 1 / math.sqrt(1 + mu**2)))
    assert e[8:] @ -y == pytest.approx(np.full(8, 1 / math.sqrt(1 + mu**2)))
    # A pinch on opposite faces balances, even without friction; so do three fingers 120
    # degrees apart round a cylinder.
    assert cone_imbalance(np.array([y, -y]), 0.0) == pytest.approx(0.0, abs=CONE_TOLERANCE)
    ring = np.array([rotation_about(z, 2 * math.pi * i / 3) @ y for i in range(3)])
    assert cone_imbalance(ring, 0.0) == pytest.approx(0.0, abs=CONE_TOLERANCE)
    # Fingertips resting on a top face: every force points down; the hull's nearest point is
    # the centre of the pyramid's base, cos(atan mu) below the origin.
    assert cone_imbalance(np.array([z, z, z]), mu) == pytest.approx(1 / math.sqrt(1 + mu**2))
    # A top contact and a side contact: the two nearest edges meet halfway, 0.316 from it.
    assert cone_imbalance(np.array([y, z]), mu) == pytest.approx(
        math.sqrt(2) / 2 * (1 - mu) / math.sqrt(1 + mu**2)
    )
    # Two contacts on the slopes of a ridge, beta above horizontal: the cones balance when
    # beta is inside the pyramid's half-angle (atan(mu cos(pi/8)) = 24.8 deg) and not above it.
    for beta, holds in ((20.0, True), (30.0, False), (60.0, False)):
        b = math.radians(beta)
        slopes = np.array([[math.cos(b), 0.0, math.sin(b)], [-math.cos(b), 0.0, math.sin(b)]])
        assert (cone_imbalance(slopes, mu) <= CONE_TOLERANCE) is holds, beta
    # A wider cone lets the steeper ridge balance.
    b = math.radians(30.0)
    slopes = np.array([[math.cos(b), 0.0, math.sin(b)], [-math.cos(b), 0.0, math.sin(b)]])
    assert cone_imbalance(slopes, 1.0) <= CONE_TOLERANCE


def test_cones_balance_agrees_with_the_least_squares():
    # The separating-plane shortcut gives the least squares' answer: on random contacts and
    # on axis-aligned ones (a voxel cloud's normals), two and three of them, three mu.
    rng = np.random.default_rng(7)
    seen = set()
    for i in range(600):
        n = rng.normal(size=(2 + i % 2, 3))
        if i % 3 == 0:
            n = np.round(n)
        if np.any(np.linalg.norm(n, axis=1) == 0):
            continue
        mu = (0.3, 0.5, 1.0)[i % 3]
        holds = cone_imbalance(n, mu) <= CONE_TOLERANCE
        assert cones_balance(n, mu) is holds
        seen.add(holds)
    assert seen == {True, False}


PLATE = (0.15, 0.15, 0.01)  # half extents: a 30 x 30 x 2 cm plate, wider than the open hand


def test_fingertips_resting_on_a_top_face_are_no_grasp(barrett):
    cloud = _box_cloud(PLATE, spacing_m=0.004)
    # Seeds near the plate's centre: its sides are out of the open hand's reach.
    top = np.flatnonzero(
        (cloud.normals_world[:, 2] > 0.99) & (np.abs(cloud.points_world[:, :2]).max(axis=1) < 0.03)
    )
    poses = np.array(
        [
            palm_frame(cloud.points_world[i], cloud.normals_world[i], math.radians(a))
            @ make_pose(t=(0.0, 0.0, -0.004))
            for i in top[:: max(1, len(top) // 10)]
            for a in (0.0, 60.0, 90.0)
        ]
    )
    # Without the cone test, the fingers' pressing directions pass (they squeeze toward the
    # palm's axis) and fingertips resting on the plate's top are grasps.
    no_cones = EigengraspHand(description="barrett", friction_mu=None)
    before, _ = no_cones.close_many(cloud, poses, 0.0)
    on_top = [g for g in before if g is not None and np.all(g.contact_normals_world[:, 2] > 0.9)]
    assert len(on_top) >= 2
    grasps, reasons = barrett.close_many(cloud, poses, 0.0)
    for g in grasps:
        assert g is None or cone_imbalance(g.contact_normals_world, 0.5) <= CONE_TOLERANCE
    for g_before, r in zip(before, reasons, strict=True):
        if g_before is not None and np.all(g_before.contact_normals_world[:, 2] > 0.9):
            assert r == "no opposition"
        if g_before is not None and cone_imbalance(g_before.contact_normals_world, 0.5) > 0.1:
            assert r == "no opposition"
    assert "no opposition" in _check_agree(barrett, cloud, poses[:6], support_z_m=0.0)


def test_a_side_pinch_is_accepted_by_the_cone_test(barrett):
    # A 6 x 6 x 2 cm box from above: the fingertips reach its sides (normals horizontal,
    # opposite), the pinch balances.
    cloud = _box_cloud((0.03, 0.03, 0.01), spacing_m=0.003)
    poses = _top_poses(cloud)
    grasps, _ = barrett.close_many(cloud, poses, 0.0)
    found = [i for i, g in enumerate(grasps) if g is not None]
    assert len(found) >= 3
    for i in found:
        g = grasps[i]
        assert g is not None
        assert np.abs(g.contact_normals_world[:, 2]).max() < 0.5  # on the sides
        assert cone_imbalance(g.contact_normals_world, 0.5) <= CONE_TOLERANCE
    assert "" in _check_agree(barrett, cloud, poses[found[:3]], support_z_m=0.0)


def test_a_tilted_candidate_whose_open_hand_goes_through_the_table_is_levelled(barrett):
    cloud = _box_cloud(BAR, spacing_m=0.003)
    top = _top_poses(cloud)
    # Tilt each top pose by 25 degrees about its closing axis, about the TCP: the open
    # fingers (14 cm long) then reach about 6 cm into the table.
    tilt = make_pose(rotation_about((0, 1, 0), math.radians(25)))
    poses = np.array([T @ tilt for T in top])
    stiff = EigengraspHand(description="barrett", max_level_deg=0.0)
    stiff_grasps, stiff_reasons = stiff.close_many(cloud, poses, 0.0)
    assert stiff_reasons.count("support") >= len(poses) // 2
    grasps, _ = barrett.close_many(cloud, poses, 0.0)
    found = [(T, g) for T, g in zip(poses, grasps, strict=True) if g is not None]
    levelled = [(T, g) for T, g in found if not np.allclose(g.T_world_gripper[:3, 2], T[:3, 2])]
    assert levelled
    assert len(found) > sum(g is not None for g in stiff_grasps)
    for T, g in levelled:
        G = g.T_world_gripper
        assert G[:3, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)  # straight down
        # The TCP stays above the seed's TCP (levelled about it, maybe retreated up).
        assert G[:2, 3] == pytest.approx(T[:2, 3], abs=1e-9)
        assert G[2, 3] >= T[2, 3] - 1e-9
    # As many grasps as from the top poses themselves: levelling undoes the tilt.
    upright, _ = barrett.close_many(cloud, top, 0.0)
    assert len(levelled) <= sum(g is not None for g in upright)
    assert "" in _check_agree(barrett, cloud, poses[:9], support_z_m=0.0)
