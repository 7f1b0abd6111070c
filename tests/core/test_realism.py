"""Realism knobs: each does what docs/config.md says, all off leaves the views alone, seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import sphere_views

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.geometry import invert, rotation_angle_rad
from taskgrasp_core.realism import RealismSettings, apply_realism, realism_rng
from taskgrasp_core.types import RGBDView


@pytest.fixture(scope="module")
def views():
    """Sphere views with a floor behind the sphere, so there are depth edges and background."""
    out = []
    for v in sphere_views(radius_m=0.03)[0]:
        depth = np.where(v.depth_m > 0, v.depth_m, 0.9)
        out.append(RGBDView(v.camera, v.rgb, depth, v.mask, np.full(depth.shape, 1e-6)))
    return out


def _run(views, **knobs):
    return apply_realism(views, RealismSettings(**knobs), realism_rng(3))


def test_all_knobs_off_returns_the_views_unchanged(views):
    out = _run(views)
    assert all(a is b for a, b in zip(out, views, strict=True))
    assert not RealismSettings().active


def test_calibration_error_moves_the_told_pose_by_exactly_the_level(views):
    out = _run(views, extrinsic_translation_mm=5.0, extrinsic_rotation_deg=2.0)
    for a, b in zip(views, out, strict=True):
        E = invert(a.camera.T_world_cam) @ b.camera.T_world_cam
        assert np.linalg.norm(E[:3, 3]) == pytest.approx(0.005, rel=1e-9)
        assert math.degrees(rotation_angle_rad(np.eye(3), E[:3, :3])) == pytest.approx(2.0)
        assert np.array_equal(a.depth_m, b.depth_m) and np.array_equal(a.mask, b.mask)
    # Each view gets its own error.
    d = [out[i].camera.T_world_cam[:3, 3] - views[i].camera.T_world_cam[:3, 3] for i in (0, 1)]
    assert not np.allclose(d[0], d[1])


def test_mask_erosion_dilation_and_blobs(views):
    v = views[0]
    eroded = _run(views, mask_erosion_px=2)[0].mask
    dilated = _run(views, mask_dilation_px=2)[0].mask
    assert eroded.sum() < v.mask.sum() < dilated.sum()
    assert not (eroded & ~v.mask).any() and not (v.mask & ~dilated).any()
    blobs = _run(views, spurious_blobs=3, spurious_blob_radius_px=2)[0].mask
    extra = blobs & ~v.mask
    import cv2

    disc = int(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)).sum())
    assert disc <= extra.sum() <= 3 * disc  # three discs of radius 2, maybe overlapping
    assert (v.mask & ~blobs).sum() == 0


def test_depth_holes_remove_about_the_asked_fraction_of_object_pixels(views):
    v = views[0]
    out = _run(views, depth_hole_fraction=0.2, depth_hole_radius_px=2)[0]
    lost = (v.mask & (out.depth_m == 0)).sum() / v.mask.sum()
    assert 0.08 < lost < 0.3
    assert np.all(out.depth_var_m2[out.depth_m == 0] == 0)


def test_flying_pixels_lie_between_the_near_and_far_side_of_edges(views):
    v = views[0]
    out = _run(views, flying_pixel_fraction=1.0)[0]
    moved = out.depth_m != v.depth_m
    assert moved.sum() > 20
    # Moved pixels sit on the sphere's silhouette, between the sphere's depth and the floor's.
    assert np.all(out.depth_m[moved] >= v.depth_m[v.mask].min() - 1e-9)
    assert np.all(out.depth_m[moved] <= 0.9 + 1e-9)
    assert np.abs(out.depth_m - v.depth_m)[~moved].max() == 0


def test_the_same_seed_gives_the_same_errors(views):
    knobs = {"depth_hole_fraction": 0.1, "mask_dilation_px": 1, "extrinsic_translation_mm": 3.0}
    a, b = _run(views, **knobs), _run(views, **knobs)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.depth_m, y.depth_m) and np.array_equal(x.mask, y.mask)
        assert np.array_equal(x.camera.T_world_cam, y.camera.T_world_cam)


@pytest.mark.parametrize(
    ("knobs", "key"),
    [
        ({"extrinsic_translation_mm": -1.0}, "realism.extrinsic_translation_mm"),
        ({"depth_hole_fraction": 1.5}, "realism.depth_hole_fraction"),
        ({"spurious_blob_radius_px": 0}, "realism.spurious_blob_radius_px"),
        ({"flying_edge_jump_m": 0.0}, "realism.flying_edge_jump_m"),
    ],
)
def test_bad_levels_name_the_key(knobs, key):
    with pytest.raises(ConfigError, match=key):
        RealismSettings(**knobs)


def test_the_pipeline_applies_the_knobs_from_the_config(compose):
    from taskgrasp_core.config import unpack

    s = unpack(compose("realism.mask_dilation_px=3", "realism.extrinsic_rotation_deg=1.5"))
    assert s.realism.mask_dilation_px == 3 and s.realism.extrinsic_rotation_deg == 1.5
    assert s.realism.active and not unpack(compose()).realism.active
