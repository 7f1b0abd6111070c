"""TSDF fusion of analytic views of a sphere: the surface, normals and variation it returns."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import sphere_views

from taskgrasp_core.errors import InputError
from taskgrasp_plugins.fusion.cloud_ops import local_geometry, voxel_resample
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
