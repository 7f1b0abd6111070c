"""TSDF fusion of analytic views of a sphere: the surface, normals and variation it returns."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import sphere_views

from taskgrasp_core.errors import InputError
from taskgrasp_plugins.fusion.cloud_ops import local_geometry, make_cloud, voxel_resample
from taskgrasp_plugins.fusion.tsdf import TsdfFusion


def test_sphere_surface_radius_and_outward_normals():
    views, centre = sphere_views(radius_m=0.03)
    cloud = TsdfFusion().fuse(views)
    assert len(cloud) > 300
    r = np.linalg.norm(cloud.points_world - centre, axis=1)
    assert np.median(r) == pytest.approx(0.03, abs=0.0015)
    radial = (cloud.points_world - centre) / r[:, None]
    cos = np.einsum("ij,ij->i", radial, cloud.normals_world)
    assert np.median(cos) > 0.97 and np.mean(cos > 0) > 0.99
    assert np.all(cloud.uncertainty == 0.0)  # the TSDF models no uncertainty
    assert np.all((cloud.surface_variation >= 0) & (cloud.surface_variation <= 1 / 3 + 1e-9))


def test_empty_masks_are_rejected():
    views, _ = sphere_views()
    empty = [
        type(v)(v.camera, v.rgb, v.depth_m, np.zeros_like(v.mask), v.depth_var_m2) for v in views
    ]
    with pytest.raises(InputError, match="no view has object pixels"):
        TsdfFusion().fuse(empty)
    with pytest.raises(InputError, match="no views"):
        TsdfFusion().fuse([])


def test_surface_variation_plane_and_blob():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(-1, 1, (500, 2)), np.zeros(500)])
    u, n = local_geometry(plane, k=16)
    assert np.all(u < 1e-9)
    assert np.allclose(np.abs(n[:, 2]), 1.0)
    blob = rng.normal(size=(2000, 3))
    u_blob, _ = local_geometry(blob, k=64)
    assert np.median(u_blob) > 0.15  # near 1/3 for an isotropic neighbourhood


def test_voxel_resample_is_uniform():
    pts = np.repeat(np.array([[0.0005, 0.0005, 0.0], [0.0105, 0.0, 0.0]]), 5, axis=0)
    nrm = np.tile([0.0, 0.0, 1.0], (10, 1))
    p, n, v = voxel_resample(pts, nrm, np.arange(10.0), 0.01)
    assert len(p) == 2
    assert np.allclose(sorted(v), [2.0, 7.0])


def _arc(radius_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Dense points of the upper half of a cylinder along x (its flanks included, as four
    cameras from above see a lying shaft) and the radial outward normals."""
    phi = rng.uniform(-np.pi / 2, np.pi / 2, 20000)  # 0: the top, +-pi/2: the flanks
    x = rng.uniform(-0.03, 0.03, 20000)
    normals = np.column_stack([np.zeros_like(phi), np.sin(phi), np.cos(phi)])
    return np.column_stack([x, radius_m * normals[:, 1], radius_m * normals[:, 2]]), normals


def test_pca_refinement_keeps_the_fused_normal_where_a_thin_part_is_round():
    """On a 6.5 mm shaft the 16 resampled neighbours span the visible arc: their PCA normal
    points up even on the flanks. With pca_max_deg the fused normal stays there; on a plane
    the PCA normal still replaces noisy fused normals."""
    rng = np.random.default_rng(3)
    pts, radial = _arc(0.00325, rng)
    var = np.zeros(len(pts))
    pca_only = make_cloud(pts, radial, var, 0.003, 16)
    kept = make_cloud(pts, radial, var, 0.003, 16, pca_max_deg=45.0)
    r = pca_only.points_world[:, 1:] / np.linalg.norm(pca_only.points_world[:, 1:], axis=1)[:, None]
    flank = np.abs(r[:, 0]) > 0.8  # more than 53 degrees from the top
    assert flank.sum() >= 5
    cos_pca = np.einsum("ij,ij->i", pca_only.normals_world[:, 1:], r)
    assert np.median(cos_pca[flank]) < 0.9  # flattened upward, over 25 degrees off
    cos = np.einsum("ij,ij->i", kept.normals_world[:, 1:], r)
    assert np.all(cos[flank] > 0.95)  # the radial normal survives
    # A plane with fused normals tilted up to 30 degrees: PCA still refines every point.
    plane = np.column_stack([rng.uniform(-0.03, 0.03, (5000, 2)), np.zeros(5000)])
    tilt = np.radians(rng.uniform(-30, 30, 5000))
    noisy = np.column_stack([np.sin(tilt), np.zeros(5000), np.cos(tilt)])
    refined = make_cloud(plane, noisy, np.zeros(5000), 0.003, 16, pca_max_deg=45.0)
    assert np.all(refined.normals_world[:, 2] > 0.999)
