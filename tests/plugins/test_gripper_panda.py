"""Closing the Panda jaw against synthetic clouds, the seed frames, and the table filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgrasp_core.geometry import make_pose
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import SurfaceCloud
from taskgrasp_plugins.constraints.criteria import ContactAngle, TableClearance
from taskgrasp_plugins.grippers.panda import PandaGripper
from taskgrasp_plugins.grippers.panda_spec import opening_m
from taskgrasp_plugins.grippers.sampling import SeedSampler, seed_frame


def box_cloud(size=(0.03, 0.12, 0.04), centre=(0.5, 0.0, 0.03), step=0.002) -> SurfaceCloud:
    """Points on the faces of an axis-aligned box with outward normals."""
    c = np.asarray(centre)
    h = np.asarray(size) / 2
    pts, nrm = [], []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        a = np.arange(-h[others[0]], h[others[0]] + 1e-9, step)
        b = np.arange(-h[others[1]], h[others[1]] + 1e-9, step)
        A, B = np.meshgrid(a, b)
        for sign in (-1, 1):
            p = np.zeros((A.size, 3))
            p[:, others[0]], p[:, others[1]], p[:, axis] = A.ravel(), B.ravel(), sign * h[axis]
            n = np.zeros_like(p)
            n[:, axis] = sign
            pts.append(p + c)
            nrm.append(n)
    P, N = np.concatenate(pts), np.concatenate(nrm)
    return SurfaceCloud(P, N, np.zeros(len(P)), np.zeros(len(P)))


def top_down(x=0.5, y=0.0, z=0.04) -> np.ndarray:
    # approach -z, closing axis along world x
    R = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    return make_pose(R, (x, y, z))


def test_closing_across_the_box_finds_both_faces():
    cloud = box_cloud()
    g = PandaGripper().close_on(cloud, top_down(), support_z_m=0.01)
    assert g is not None
    assert opening_m(g.joint_positions) == pytest.approx(0.03, abs=1e-6)
    assert sorted(g.contacts_world[:, 0]) == pytest.approx([0.485, 0.515], abs=1e-3)
    # re-centred between the contacts, fingers pressing into the faces
    assert g.T_world_gripper[0, 3] == pytest.approx(0.5, abs=1e-6)
    cos = np.einsum("ij,ij->i", g.finger_directions_world, g.contact_normals_world)
    assert np.allclose(cos, -1.0)
    ctx = ScoringContext(cloud, PandaGripper().spec, 0.01, "handover", "box")
    assert ContactAngle()(g, ctx) == pytest.approx(1.0)


def test_off_centre_open_hand_backs_off_or_collides():
    cloud = box_cloud()
    # +y finger starting 1 cm inside the box: the hand backs off and still closes.
    g = PandaGripper().close_on(cloud, top_down(x=0.465), 0.01)
    assert g is not None and opening_m(g.joint_positions) == pytest.approx(0.03, abs=1e-6)
    # Too far inside for the allowed back-off: rejected.
    assert PandaGripper(max_backoff_m=0.0).close_on(cloud, top_down(x=0.465), 0.01) is None


def test_too_wide_or_empty_closes_on_nothing():
    wide = box_cloud(size=(0.10, 0.12, 0.04))
    assert PandaGripper().close_on(wide, top_down(), 0.01) is None  # palm/finger collision
    assert PandaGripper().close_on(box_cloud(), top_down(y=0.3), 0.01) is None  # air


def test_seed_frame_puts_the_body_above():
    T = seed_frame(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.0)
    assert np.allclose(T[:3, 1], [1, 0, 0])  # closing axis along the normal
    assert np.allclose(T[:3, 2], [0, 0, -1])  # approach straight down
    tilted = seed_frame(np.zeros(3), np.array([1.0, 0.0, 0.0]), math.radians(20))
    assert tilted[:3, 2] @ np.array([0, 0, -1.0]) == pytest.approx(math.cos(math.radians(20)))


def test_table_clearance_filter():
    cloud = box_cloud()
    ctx = ScoringContext(cloud, PandaGripper().spec, 0.01, "handover", "box")
    g = PandaGripper().close_on(cloud, top_down(z=0.04), 0.01)
    assert g is not None and TableClearance()(g, ctx)
    low = PandaGripper(max_retreat_m=0.0).close_on(cloud, top_down(z=0.015), 0.01)
    assert low is not None and not TableClearance()(low, ctx)
    # By default the hand retreats along its approach until the fingertips clear the floor.
    raised = PandaGripper().close_on(cloud, top_down(z=0.015), 0.01)
    assert raised is not None and TableClearance()(raised, ctx)
    tip_z = raised.T_world_gripper[2, 3] - 0.0088  # fingertips 8.8 mm beyond the TCP
    assert tip_z == pytest.approx(0.01 + 0.004, abs=1e-3)
    assert opening_m(raised.joint_positions) == pytest.approx(0.03, abs=1e-6)


def test_pre_shape_opens_to_width_plus_margin():
    g = PandaGripper(pregrasp_margin_m=0.01).close_on(box_cloud(), top_down(), 0.01)
    assert g is not None and opening_m(g.pregrasp_joint_positions) == pytest.approx(0.05, abs=1e-6)


def test_sampler_generates_135_attempts_and_refines():
    cloud = box_cloud()
    gripper = PandaGripper()
    ctx = ScoringContext(cloud, gripper.spec, 0.01, "handover", "box")
    crit = ContactAngle()
    scored = []

    def score(g):
        from taskgrasp_core.types import ScoredGrasp

        s = ScoredGrasp(g, {"contact_angle": crit(g, ctx)}, crit(g, ctx))
        scored.append(s)
        return s

    gen = SeedSampler().generate(
        cloud,
        gripper,
        0.01,
        None,
        score,
        lambda g: TableClearance()(g, ctx),
        np.random.default_rng(0),
    )
    assert gen.n_seeds == 45
    assert gen.best is not None and gen.best.total >= max(c.total for c in gen.candidates)
    # weighted seeds: all weight on one point -> every seed is that point
    w = np.zeros(len(cloud))
    w[7] = 1.0
    seeds = SeedSampler(seed_with_replacement=True).draw_seeds(cloud, w, np.random.default_rng(0))
    assert np.all(seeds == 7)
