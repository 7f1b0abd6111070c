"""The batched planning functions against their scalar versions (issue 10, items 2 and 6):
the eigengrasp closing of many poses at once, its grids and chunks, the sampler's batched
rounds, the Panda's vectorised back-off and slab crop, the faster forward kinematics and the
table filter's hull vertices."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.ndimage import binary_dilation
from scipy.spatial import cKDTree

from taskgrasp_core import hands
from taskgrasp_core.errors import InputError
from taskgrasp_core.geometry import column_median, cross3, make_pose, rotation_about
from taskgrasp_core.hands import link_geometry, link_hull_vertices, link_poses
from taskgrasp_core.types import Grasp, SurfaceCloud
from taskgrasp_plugins.grippers import eigengrasp as eg
from taskgrasp_plugins.grippers.eigengrasp import BandGrid, EigengraspHand
from taskgrasp_plugins.grippers.eigengrasp_batch import LinkChunks, NearGrid
from taskgrasp_plugins.grippers.panda import PandaGripper
from taskgrasp_plugins.grippers.sampling import SeedSampler, palm_frame, seed_frame
from tests.plugins.test_hand_contract import cylinder, write_tri_hand

FIELDS = (
    "T_world_gripper",
    "amplitudes",
    "joint_positions",
    "contacts_world",
    "contact_normals_world",
    "finger_directions_world",
    "pregrasp_amplitudes",
    "pregrasp_joint_positions",
)


@pytest.fixture(scope="module")
def tri(tmp_path_factory: pytest.TempPathFactory) -> EigengraspHand:
    return EigengraspHand(description=str(write_tri_hand(tmp_path_factory.mktemp("tri"))))


def _same(a: Grasp | None, b: Grasp | None) -> bool:
    if a is None or b is None:
        return a is b
    return a.contact_links == b.contact_links and all(
        np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS
    )


def _poses_around(cloud: SurfaceCloud, n: int, seed: int, angles=(0.0, 60.0, 120.0)):
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(cloud), n, replace=False)
    return np.array(
        [
            palm_frame(cloud.points_world[i], cloud.normals_world[i], math.radians(a))
            @ make_pose(t=(0.0, 0.0, -0.004))
            for i in idx
            for a in angles
        ]
    )


def _check_agree(hand: EigengraspHand, cloud: SurfaceCloud, poses, support_z_m: float):
    grasps, reasons = hand.close_many(cloud, poses, support_z_m)
    seen = set()
    for T, g, r in zip(poses, grasps, reasons, strict=True):
        ref = hand.close_on(cloud, T, support_z_m)
        assert r == hand.last_rejection
        assert _same(ref, g)
        seen.add(r)
    return seen


def test_batched_closing_equals_close_on_for_the_three_finger_hand(tri: EigengraspHand):
    cloud = cylinder(radius=0.02, z0=0.0, z1=0.1)
    poses = list(_poses_around(cloud, 10, 0))
    # The reference's fixtures: a palm inside the object, a hand below the table, nothing.
    poses += [make_pose(t=(0, 0, 0.07)), np.eye(4), make_pose(t=(0.5, 0, 0))]
    seen = _check_agree(tri, cloud, np.array(poses), support_z_m=0.005)
    assert "" in seen and len(seen) >= 3  # grasps and at least two kinds of rejection


def test_batched_closing_equals_close_on_for_the_barrett_hand():
    hand = EigengraspHand(description="barrett")
    cloud = _box_cloud((0.03, 0.02, 0.06), spacing_m=0.003)  # standing on the table z = 0
    poses = _poses_around(cloud, 8, 1)
    seen = _check_agree(hand, cloud, poses, support_z_m=0.0)
    assert "" in seen  # some candidates grasp the box


def test_closing_like_a_grasp_keeps_its_spread_in_both_closings():
    hand = EigengraspHand(description="barrett")
    cloud = _box_cloud((0.03, 0.02, 0.06), spacing_m=0.003)
    poses = _poses_around(cloud, 8, 1)
    grasps, _ = hand.close_many(cloud, poses, 0.0)
    spread = hand._spread_eigengrasps()
    first = hand._spreads()[0][spread]
    # A grasp at a spread other than the first, so "keeps" differs from "the first".
    others = [g for g in grasps if g is not None]
    like = next(g for g in others if not np.array_equal(g.amplitudes[spread], first))
    (k,) = hand.spreads_like(like)
    assert np.array_equal(hand._spreads()[k][spread], like.pregrasp_amplitudes[spread])
    kept, reasons = hand.close_many(cloud, poses, 0.0, like=like)
    assert any(g is not None for g in kept)
    for T, g, r in zip(poses, kept, reasons, strict=True):
        ref = hand.close_on(cloud, T, 0.0, like=like)
        assert r == hand.last_rejection and _same(ref, g)
        if g is not None:
            assert np.array_equal(g.amplitudes[spread], like.amplitudes[spread])


def test_spreads_like_tries_every_spread_without_a_grasp_of_the_hand():
    hand = EigengraspHand(description="barrett")
    cloud = _box_cloud((0.03, 0.02, 0.06), spacing_m=0.003)
    grasps, _ = hand.close_many(cloud, _poses_around(cloud, 8, 1), 0.0)
    g = next(g for g in grasps if g is not None)
    every = list(range(len(hand.spread_values)))
    assert hand.spreads_like(None) == every
    odd = g.pregrasp_amplitudes + 0.0123  # a spread this configuration does not try
    assert hand.spreads_like(replace(g, pregrasp_amplitudes=odd)) == every


def _box_cloud(half, spacing_m: float) -> SurfaceCloud:
    """Points and outward normals on the five visible faces of a box standing on z = 0."""
    h = np.asarray(half)
    pts, nrm = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            if axis == 2 and sign < 0:
                continue  # the face on the table is not seen
            u, v = [k for k in range(3) if k != axis]
            a, b = np.meshgrid(
                np.arange(-h[u], h[u] + 1e-9, spacing_m), np.arange(-h[v], h[v] + 1e-9, spacing_m)
            )
            p = np.zeros((a.size, 3))
            p[:, axis], p[:, u], p[:, v] = sign * h[axis], a.ravel(), b.ravel()
            n = np.zeros_like(p)
            n[:, axis] = sign
            pts.append(p)
            nrm.append(n)
    p = np.concatenate(pts) + (0.0, 0.0, h[2])
    return SurfaceCloud(p, np.concatenate(nrm), np.zeros(len(p)), np.zeros(len(p)))


def test_near_grid_never_misses_a_point_within_its_reach():
    rng = np.random.default_rng(4)
    cloud = rng.uniform(-0.05, 0.05, (300, 3))
    reach = 0.012
    grid = NearGrid(cloud, reach, voxel_m=0.004)
    probe = rng.uniform(-0.08, 0.08, (5000, 3))
    d, _ = cKDTree(cloud).query(probe)
    near = grid.near(probe)
    assert np.all(near[d <= reach])  # conservative: no false "far"
    assert not np.any(near[d > reach * math.sqrt(3) + 3 * 0.004])  # and not everything near


def test_link_chunks_cover_every_point_once_within_their_radii():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.03, 0.03, (400, 3))
    ch = LinkChunks.of(pts, cell_m=0.01)
    assert np.array_equal(ch.points, pts[ch.order])
    assert np.array_equal(np.sort(ch.order), np.arange(len(pts)))
    d = np.linalg.norm(ch.points - ch.centres[ch.chunk_of], axis=1)
    assert np.all(d <= ch.radii[ch.chunk_of] + 1e-15)
    assert np.all(ch.radii <= 0.01 * math.sqrt(3) + 1e-12)


def test_band_grid_mask_equals_scipy_dilation():
    rng = np.random.default_rng(6)
    pts = rng.uniform(-0.04, 0.04, (2000, 3)) * (1.0, 1.0, 0.3)
    grid = BandGrid(pts, band_m=0.002)
    idx = np.floor((pts - grid.origin) / grid.voxel_m).astype(np.int64)
    occ = np.zeros(grid.mask.shape, dtype=bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    g = np.arange(-2, 3)
    ball = (g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2) <= 4
    assert np.array_equal(grid.mask, binary_dilation(occ, structure=ball))
    far = np.array([[1.0, 1.0, 1.0], [-1.0, 0.0, 0.0]])  # outside the grid: never touching
    assert not np.any(grid.touches(far))


def test_sampler_batched_rounds_give_the_same_generation(tri: EigengraspHand, monkeypatch):
    cloud = cylinder(radius=0.02, z0=0.0, z1=0.1)

    def run():
        return SeedSampler(n_seeds=8, refine_iterations=2).generate(
            cloud,
            tri,
            -0.5,
            None,
            lambda g: _scored(g),
            lambda g: True,
            np.random.default_rng(3),
        )

    batched = run()
    monkeypatch.delattr(EigengraspHand, "close_many")  # the sampler falls back to close_on
    single = run()
    assert batched.rejected == single.rejected and batched.n_closed == single.n_closed
    assert batched.best is not None and single.best is not None
    assert _same(batched.best.grasp, single.best.grasp)
    assert [c.total for c in batched.candidates] == [c.total for c in single.candidates]


def _scored(g: Grasp):
    from taskgrasp_core.types import ScoredGrasp

    return ScoredGrasp(g, {}, float(len(g.contacts_world)) - float(g.amplitudes[0]))


def _backoff_loop(gripper: PandaGripper, y, face_m, thickness_m):
    """The back-off as it was written before it was vectorised: one shift at a time."""
    m = gripper.collision_margin_m
    ys = np.sort(y)

    def clear(s):
        lo = np.searchsorted(ys, face_m + s - m, side="left")
        hi = np.searchsorted(ys, face_m + s + thickness_m + m, side="right")
        return bool(hi == lo)

    if clear(0.0):
        return 0.0
    for s in ys - face_m + m + 1e-4:
        if 0.0 < s <= gripper.max_backoff_m and clear(float(s)):
            return float(s)
    return None


def test_panda_backoff_equals_the_one_shift_at_a_time_loop():
    gripper = PandaGripper()
    rng = np.random.default_rng(7)
    results = set()
    for _ in range(300):
        y = rng.uniform(0.0, 0.12, rng.integers(0, 40))
        got = gripper._backoff(y, 0.04, 0.0264)
        assert got == _backoff_loop(gripper, y, 0.04, 0.0264)
        results.add(got is None if got is None else got == 0.0)
    assert results == {True, False}  # shifts of zero, of more, and no shift at all


def test_panda_slab_crop_changes_no_grasp(monkeypatch):
    gripper = PandaGripper(max_level_deg=60.0, contact_inset_m=0.002, max_retreat_m=0.02)
    cloud = cylinder(radius=0.015, z0=0.0, z1=0.12)
    rng = np.random.default_rng(8)
    idx = rng.choice(len(cloud), 30, replace=False)
    poses = [
        seed_frame(cloud.points_world[i], cloud.normals_world[i], a)
        @ make_pose(t=-gripper.seed_point_tcp + (0.0, 0.004, 0.0))
        for i in idx
        for a in (0.0, 0.35, -0.35)
    ]
    cropped = [gripper.close_on(cloud, T, 0.0) for T in poses]
    monkeypatch.setattr(PandaGripper, "_slabs", lambda self: (np.inf, -np.inf, np.inf))
    whole = [gripper.close_on(cloud, T, 0.0) for T in poses]
    assert all(_same(a, b) for a, b in zip(cropped, whole, strict=True))
    assert sum(g is not None for g in whole) >= 10


def _link_poses_by_4x4(spec, q):
    """Forward kinematics with a full 4 x 4 product per joint (the form before the speed-up)."""
    index = {n: i for i, n in enumerate(spec.joint_names)}
    poses = {spec.root_link: np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()}
    for j in spec.kinematic_joints:
        T = poses[j.parent] @ j.T_parent_joint
        if j.kind != "fixed" and j.name in index:
            M = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
            v = q[:, index[j.name]]
            if j.kind == "prismatic":
                M[:, :3, 3] = v[:, None] * j.axis
            else:
                M[:, :3, :3] = np.stack([rotation_about(j.axis, a) for a in v])
            T = T @ M
        poses[j.child] = T
    return poses


@pytest.mark.parametrize("hand", ["barrett", "panda"])
def test_link_poses_agree_with_full_joint_products(hand):
    spec = EigengraspHand(description=hand).spec
    lim = spec.limits
    q = np.random.default_rng(9).uniform(lim[:, 0], lim[:, 1], (20, len(lim)))
    fast, ref = link_poses(spec, q), _link_poses_by_4x4(spec, q)
    assert set(fast) == set(ref)
    for link in ref:
        assert fast[link] == pytest.approx(ref[link], abs=1e-14)


def test_hull_vertices_without_sampling_equal_the_link_geometry(monkeypatch):
    spec = EigengraspHand(description="barrett").spec
    # Empty caches: the hulls are computed from the meshes, not taken from the geometry.
    monkeypatch.setattr(hands, "_GEOMETRY_CACHE", {})
    monkeypatch.setattr(hands, "_HULL_CACHE", {})
    hulls = link_hull_vertices(spec)
    geometry = link_geometry(spec)
    assert set(hulls) == set(geometry)
    for link, geom in geometry.items():
        assert np.array_equal(hulls[link], geom.hull_vertices)


def test_grid_lookup_reads_false_outside_and_the_mask_inside():
    mask = np.zeros((3, 4, 5), dtype=bool)
    mask[1, 2, 3] = True
    padded = np.pad(mask, 1)
    origin, voxel = np.zeros(3), 0.01
    pts = np.array([[0.015, 0.025, 0.035], [0.005, 0.025, 0.035], [-0.5, 0.025, 0.035], [9, 9, 9]])
    assert eg.grid_lookup(padded, origin, voxel, pts).tolist() == [True, False, False, False]


def test_column_median_is_numpys_median_to_the_last_bit():
    rng = np.random.default_rng(10)
    for k in (1, 2, 3, 4, 7, 10):
        x = rng.normal(size=(k, 3))
        assert np.array_equal(column_median(x), np.median(x, axis=0))
    with pytest.raises(InputError, match="no values"):
        column_median(np.zeros((0, 3)))


def test_cross3_is_numpys_cross_to_the_last_bit():
    rng = np.random.default_rng(11)
    for _ in range(200):
        a, b = rng.normal(size=3) * 10.0 ** rng.integers(-3, 3), rng.normal(size=3)
        assert np.array_equal(cross3(a, b), np.cross(a, b))
