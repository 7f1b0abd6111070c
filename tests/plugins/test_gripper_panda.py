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
from taskgrasp_plugins.grippers.panda_spec import opening_m, panda_grasp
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


def test_too_wide_or_empty_closes_on_nothing_and_says_why():
    wide = box_cloud(size=(0.10, 0.12, 0.04))
    hand = PandaGripper()
    assert hand.close_on(wide, top_down(), 0.01) is None  # palm/finger collision
    assert hand.last_rejection == "collision"
    assert hand.close_on(box_cloud(), top_down(y=0.3), 0.01) is None  # air
    assert hand.last_rejection == "no contact"
    assert hand.close_on(box_cloud(), top_down(), 0.01) is not None
    assert hand.last_rejection == ""
    stuck = PandaGripper(max_backoff_m=0.0)
    assert stuck.close_on(box_cloud(), top_down(x=0.465), 0.01) is None
    assert stuck.last_rejection == "collision"  # the +y finger would start inside the box


def test_sampler_counts_the_pandas_rejections_by_reason():
    # A box wider than the open jaw: every candidate collides or touches only one face.
    wide = box_cloud(size=(0.10, 0.12, 0.04))
    ctx = ScoringContext(wide, PandaGripper().spec, 0.01, "handover", "box")
    from taskgrasp_core.scoring import Scorer

    scorer = Scorer({"contact_angle": ContactAngle()}, {"contact_angle": 1.0}, ctx)
    gen = SeedSampler(n_seeds=10).generate(
        wide, PandaGripper(), 0.01, None, scorer, lambda g: True, np.random.default_rng(0)
    )
    assert gen.rejected and set(gen.rejected) <= {"collision", "no contact"}
    assert "no grasp" not in gen.rejected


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


def plate_cloud(thickness=0.003, width=0.04, length=0.06, centre=(0.5, 0.0), support_z=0.01):
    """A thin plate lying on the support: top face plus side edges whose normals tilt 45 deg
    up (what a 2 mm TSDF makes of a spoon's rim), and a few fusion artefacts under it."""
    cx, cy = centre
    xs = np.arange(cx - length / 2, cx + length / 2 + 1e-9, 0.002)
    ys = np.arange(cy - width / 2, cy + width / 2 + 1e-9, 0.002)
    X, Y = np.meshgrid(xs, ys)
    top = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, support_z + thickness)])
    pts, nrm = [top], [np.tile([0.0, 0.0, 1.0], (len(top), 1))]
    s = math.sqrt(0.5)
    for sign in (-1.0, 1.0):
        for z in np.arange(support_z + 0.001, support_z + thickness + 1e-9, 0.001):
            e = np.column_stack([xs, np.full(len(xs), cy + sign * width / 2), np.full(len(xs), z)])
            pts.append(e)
            nrm.append(np.tile([0.0, sign * s, s], (len(xs), 1)))
    under = np.column_stack([xs, np.full(len(xs), cy), np.full(len(xs), support_z - 0.006)])
    pts.append(under)
    nrm.append(np.tile([0.0, 0.0, -1.0], (len(xs), 1)))
    P, N = np.concatenate(pts), np.concatenate(nrm)
    return SurfaceCloud(P, N, np.zeros(len(P)), np.zeros(len(P)))


def _width(g):
    """Opening between the pads of a Panda grasp (the sum of its two finger joints)."""
    return float(g.joint_positions[0] + g.joint_positions[1])


FLAT = dict(
    support_clearance_m=0.0,
    max_retreat_m=0.02,
    max_level_deg=60.0,
    contact_inset_m=0.002,
    below_support_tol_m=0.001,
)


def tilted_plate_pinch(support: float, roll_rad: float = 0.0) -> tuple[SurfaceCloud, np.ndarray]:
    """A 6 mm plate on the support and a pinch of its +y edge sampled from a 45-degree normal
    (rolled ``roll_rad`` about the closing axis): the fingers reach below the support until
    retreated and levelled."""
    cloud = plate_cloud(thickness=0.006, support_z=support)
    edge = np.array([0.5, 0.02, support + 0.004])
    T = seed_frame(edge, np.array([0.0, math.sqrt(0.5), math.sqrt(0.5)]), roll_rad)
    return cloud, T @ make_pose(t=(0.0, -(0.04 - 0.004), 0.0))


def test_flat_object_pinched_level_with_fingertips_on_the_support():
    support = 0.01
    cloud, T = tilted_plate_pinch(support)
    ctx = ScoringContext(cloud, PandaGripper().spec, support, "handover", "plate")
    touching = TableClearance(fingertip_clearance_m=-0.001)
    # The paper's closing follows the tilted normal: the lower finger would dig into the
    # support, and neither the retreat nor the table filter let it through.
    g0 = PandaGripper().close_on(cloud, T, support)
    assert g0 is None or not touching(g0, ctx)
    g = PandaGripper(**FLAT).close_on(cloud, T, support)
    assert g is not None and touching(g, ctx)
    assert not TableClearance()(g, ctx)  # the fingertips are on the support, not 3 mm above
    assert abs(g.T_world_gripper[2, 1]) < 1e-6  # closing axis level
    assert g.T_world_gripper[2, 2] == pytest.approx(-1.0)  # approach straight down
    assert _width(g) == pytest.approx(0.04, abs=1e-6)
    tip_z = g.T_world_gripper[2, 3] - 0.0088
    assert tip_z == pytest.approx(support, abs=1e-3)
    # A candidate tilted 10 degrees about its closing axis is levelled upright too.
    _, T20 = tilted_plate_pinch(support, math.radians(10))
    g20 = PandaGripper(**FLAT).close_on(cloud, T20, support)
    assert g20 is not None and g20.T_world_gripper[2, 2] == pytest.approx(-1.0)
    assert touching(g20, ctx)
    # With levelling off, the same candidate stays out.
    no_level = PandaGripper(**{**FLAT, "max_level_deg": 0.0}).close_on(cloud, T, support)
    assert no_level is None or not touching(no_level, ctx)


def test_points_below_the_support_are_not_the_object():
    support = 0.01
    plate = plate_cloud(thickness=0.006, support_z=support)
    # a TSDF skirt: surface 1.5 mm below the support, reaching 10 mm past the plate's edges
    ys = np.arange(-0.03, 0.03 + 1e-9, 0.002)
    skirt = np.column_stack([np.full(len(ys), 0.5), ys, np.full(len(ys), support - 0.0015)])
    P = np.concatenate([plate.points_world, skirt])
    N = np.concatenate([plate.normals_world, np.tile([0.0, 0.0, -1.0], (len(ys), 1))])
    cloud = SurfaceCloud(P, N, np.zeros(len(P)), np.zeros(len(P)))
    R = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    R[:, 0] = np.cross(R[:, 1], R[:, 2])  # closing along world y, approach down
    T = make_pose(R, (0.5, 0.0, support + 0.0088))
    keep_all = PandaGripper(**{**FLAT, "below_support_tol_m": None})
    kept = keep_all.close_on(cloud, T, support)
    g = PandaGripper(**FLAT).close_on(cloud, T, support)
    assert g is not None and _width(g) == pytest.approx(0.04, abs=1e-6)
    # kept, the skirt collides with the fingers (margin) or widens the grasp
    assert kept is None or _width(kept) > 0.05


def test_a_pad_touching_with_its_edge_is_no_grasp():
    # A 3 mm strip lying on the support: the pads end 8.8 mm past the TCP; with the TCP
    # 11 mm up only the margin below the fingertips reaches the strip.
    support = 0.01
    cloud = plate_cloud(thickness=0.003, width=0.02, support_z=support)
    T = top_down(x=0.5, y=0.0, z=support + 0.0088 + 0.0025)
    loose = PandaGripper(max_retreat_m=0.0, below_support_tol_m=0.001)
    assert loose.close_on(cloud, T, support) is not None  # the margin counts as contact
    strict = PandaGripper(max_retreat_m=0.0, below_support_tol_m=0.001, contact_inset_m=0.002)
    assert strict.close_on(cloud, T, support) is None
    # Lower, with the pads 2 mm over the strip's edge, it holds.
    T_low = top_down(x=0.5, y=0.0, z=support + 0.0088 - 0.0005)
    assert strict.close_on(cloud, T_low, support) is not None


def test_table_filter_lets_fingertips_touch_but_not_the_palm():
    cloud = box_cloud()
    ctx = ScoringContext(cloud, PandaGripper().spec, 0.01, "handover", "box")
    g = PandaGripper(max_retreat_m=0.0).close_on(cloud, top_down(z=0.0188), 0.01)
    assert g is not None  # fingertips exactly on the support
    assert not TableClearance()(g, ctx)
    assert TableClearance(fingertip_clearance_m=-0.001)(g, ctx)
    deep = PandaGripper(max_retreat_m=0.0).close_on(cloud, top_down(z=0.0168), 0.01)
    assert deep is not None and not TableClearance(fingertip_clearance_m=-0.001)(deep, ctx)
    # The palm keeps clearance_m: a horizontal approach with the hand's x axis vertical puts
    # the palm 5 mm into the support while the fingers stay 16 mm above it.
    R = np.column_stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    side = panda_grasp(
        make_pose(R, (0.5, 0.0, 0.0366)),
        0.03,
        np.array([[0.5, 0.015, 0.03], [0.5, -0.015, 0.03]]),
        np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]),
        np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]),
        0.05,
    )
    assert not TableClearance(fingertip_clearance_m=-0.01)(side, ctx)
    assert TableClearance(clearance_m=-0.01, fingertip_clearance_m=0.003)(side, ctx)


def test_only_the_pad_at_the_fingertip_grips():
    # A 5 mm plate (the planner needs 2 contact bands, 4 mm, between the pads) held 60-80 mm
    # above the support (z of its cloud): with the TCP 12 mm below it, the pads (the last
    # 17.4 mm of the fingers) pass under the plate and only the recessed part of the fingers
    # above them reaches it.
    cloud = box_cloud(size=(0.005, 0.06, 0.02), centre=(0.5, 0.0, 0.07))
    T = top_down(x=0.5, y=0.0, z=0.06 - 0.012)
    whole_face = PandaGripper(max_retreat_m=0.0, contact_inset_m=0.002)
    assert whole_face.close_on(cloud, T, support_z_m=0.0) is not None
    pad_only = PandaGripper(max_retreat_m=0.0, contact_inset_m=0.002, pad_length_m=0.0174)
    assert pad_only.close_on(cloud, T, support_z_m=0.0) is None
    assert pad_only.last_rejection == "no contact"
    # With the TCP level with the plate's middle the pads are on it: a grasp.
    g = pad_only.close_on(cloud, top_down(x=0.5, y=0.0, z=0.07), support_z_m=0.0)
    assert g is not None and _width(g) == pytest.approx(0.005, abs=1e-6)


def test_pads_are_checked_where_the_hand_ends_up():
    # The flat plate of the levelling test: sampled, the fingers reach below the support and
    # the plate lies against their recessed part; retreated and levelled, it is on the pads.
    support = 0.01
    cloud, T = tilted_plate_pinch(support)
    gripper = PandaGripper(**FLAT, pad_length_m=0.0174)
    assert gripper._close(cloud, T, np.ones(len(cloud), bool), pads_only=True) is None
    g = gripper.close_on(cloud, T, support)
    assert g is not None and _width(g) == pytest.approx(0.04, abs=1e-6)
    assert g.T_world_gripper[2, 3] - 0.0088 == pytest.approx(support, abs=1e-3)
