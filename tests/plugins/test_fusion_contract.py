"""Fusion contract, run against every fusion backend, and the pSDF's own behaviour (eq. 1).

The backends are the plugin registry's ``fusion`` plugins (a registered plugin whose module
is missing fails ``test_every_registered_plugin_imports``, it is not skipped). The contract:
analytic views of a sphere give its surface at the right radius with outward normals; empty
input is rejected with an InputError; the cloud's arrays have the documented shapes, dtypes
and ranges; the shipped config file builds the plugin. The pSDF tests check eq. 1 on single
voxels by hand and that the fused variance ``c`` follows the sensor variance.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import yaml
from plugin_params import check_plugins_import, registered
from scipy.stats import spearmanr
from synthetic import sphere_view, sphere_views

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import invert
from taskgrasp_core.plugins import load_registry
from taskgrasp_core.sensor import DepthNoiseModel, apply_depth_noise
from taskgrasp_core.types import CameraIntrinsics, CameraSpec, RGBDView, SceneLayout
from taskgrasp_plugins.fusion.psdf import PsdfFusion, gaussian_update

FUSIONS = registered("fusion")


def test_every_registered_plugin_imports():
    """A registered plugin whose module is missing or broken fails here (it is not skipped)."""
    check_plugins_import()
    assert {"tsdf", "psdf"} <= set(FUSIONS), FUSIONS


@pytest.fixture(scope="module")
def registry():
    reg, _ = load_registry()
    return reg


@pytest.fixture(scope="module")
def sphere_clouds(registry):
    """Each backend's cloud of the analytic sphere (fused once per module: fusion is the slow
    part)."""
    views, centre = sphere_views(radius_m=0.03)
    return {n: registry.create("fusion", n, {}, "fusion").fuse(views) for n in FUSIONS}, centre


def _with(view: RGBDView, **changes) -> RGBDView:
    fields = {
        "camera": view.camera,
        "rgb": view.rgb,
        "depth_m": view.depth_m,
        "mask": view.mask,
        "depth_var_m2": view.depth_var_m2,
    }
    fields.update(changes)
    return RGBDView(**fields)


# --------------------------------------------------------------------------------------------
# Contract: every fusion backend
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FUSIONS)
def test_sphere_surface_at_radius_with_outward_normals(sphere_clouds, name):
    clouds, centre = sphere_clouds
    cloud = clouds[name]
    assert len(cloud) > 300
    r = np.linalg.norm(cloud.points_world - centre, axis=1)
    assert np.median(r) == pytest.approx(0.03, abs=0.0015)
    radial = (cloud.points_world - centre) / r[:, None]
    cos = np.einsum("ij,ij->i", radial, cloud.normals_world)
    assert np.median(cos) > 0.97 and np.mean(cos > 0) > 0.98


@pytest.mark.parametrize("name", FUSIONS)
def test_cloud_arrays_have_documented_shapes_and_ranges(sphere_clouds, name):
    cloud = sphere_clouds[0][name]
    n = len(cloud)
    arrays = {
        "points_world": (n, 3),
        "normals_world": (n, 3),
        "uncertainty": (n,),
        "surface_variation": (n,),
    }
    for field, shape in arrays.items():
        value = getattr(cloud, field)
        assert value.shape == shape, field
        assert value.dtype == np.float64, field
        assert np.all(np.isfinite(value)), field
    assert np.allclose(np.linalg.norm(cloud.normals_world, axis=1), 1.0, atol=1e-6)
    assert np.all(cloud.uncertainty >= 0.0)
    u = cloud.surface_variation
    assert np.all((u >= 0) & (u <= 1 / 3 + 1e-9))


@pytest.mark.parametrize("name", FUSIONS)
def test_empty_masks_and_no_views_are_rejected(registry, name):
    fusion = registry.create("fusion", name, {}, "fusion")
    views, _ = sphere_views()
    empty = [_with(v, mask=np.zeros_like(v.mask)) for v in views]
    with pytest.raises(InputError, match="no view has object pixels"):
        fusion.fuse(empty)
    with pytest.raises(InputError, match="no views"):
        fusion.fuse([])


@pytest.mark.parametrize("name", FUSIONS)
def test_shipped_config_builds_the_plugin(registry, name):
    path = resources.files("taskgrasp_conf") / "fusion" / f"{name}.yaml"
    settings = yaml.safe_load(path.read_text())
    assert settings.pop("name") == name
    fusion = registry.create("fusion", name, settings, "fusion")
    for key, value in settings.items():
        assert getattr(fusion, key) == value, key


# --------------------------------------------------------------------------------------------
# pSDF: eq. 1 and the uncertainty it carries
# --------------------------------------------------------------------------------------------


def test_gaussian_update_by_hand():
    # a = 1, b = 2: variance ab/(a+b) = 2/3, mean (0*2 + 3*1)/3 = 1.
    d, var = gaussian_update(np.array(0.0), np.array(1.0), np.array(3.0), np.array(2.0))
    assert d == pytest.approx(1.0) and var == pytest.approx(2.0 / 3.0)
    # Sequential updates equal the inverse-variance-weighted mean, in any order.
    ds, vs = np.array([0.001, -0.002, 0.004]), np.array([1e-6, 4e-6, 2e-6])
    want_var = 1.0 / np.sum(1.0 / vs)
    want_d = want_var * np.sum(ds / vs)
    for order in ([0, 1, 2], [2, 0, 1]):
        d, var = ds[order[0]], vs[order[0]]
        for i in order[1:]:
            d, var = gaussian_update(d, var, ds[i], vs[i])
        assert d == pytest.approx(want_d, rel=1e-12) and var == pytest.approx(want_var, rel=1e-12)


def _plane_view(depth_m: float, var_m2: float) -> RGBDView:
    """A camera 0.5 m above the plane z = 0.5 - depth_m, looking straight down (32x32)."""
    intr = CameraIntrinsics(32, 32, 300.0, 300.0, 15.5, 15.5)
    T_world_cam = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV z along world -z
    T_world_cam[2, 3] = 0.5
    cam = CameraSpec("down", intr, T_world_cam)
    shape = (32, 32)
    return RGBDView(
        cam,
        np.zeros((*shape, 3), np.uint8),
        np.full(shape, depth_m),
        np.ones(shape, bool),
        np.full(shape, var_m2),
    )


def test_eq1_two_measurements_of_one_voxel():
    a, b = 1e-6, 4e-6
    d1, d2 = 0.500, 0.502
    views = [_plane_view(d1, a), _plane_view(d2, b)]
    fusion = PsdfFusion(sampling_std_voxels=0.0, occluded_std_ratio=0.0)  # eq. 1 as written
    voxels = fusion.integrate(views)
    z_cam = 0.5 - voxels.coords_world[:, 2]
    trunc = fusion.trunc_m
    both = (
        (voxels.n_views == 2)
        & (np.abs(d1 - z_cam) < trunc - 1e-4)
        & (np.abs(d2 - z_cam) < trunc - 1e-4)
    )
    assert both.sum() > 100
    want_d = ((d1 - z_cam) * b + (d2 - z_cam) * a) / (a + b)  # eq. 1
    assert np.allclose(voxels.mean_m[both], want_d[both], atol=1e-7)
    assert np.allclose(voxels.variance_m2[both], a * b / (a + b), rtol=1e-5)  # eq. 1
    assert np.allclose(voxels.c_m2, voxels.variance_m2, rtol=1e-5)  # no occlusion term
    # The extracted surface lies where the fused mean is 0 and carries the fused variance.
    cloud = fusion.fuse(views)
    z_surface = 0.5 - (d1 * b + d2 * a) / (a + b)
    assert np.median(cloud.points_world[:, 2]) == pytest.approx(z_surface, abs=5e-5)
    assert np.median(cloud.uncertainty) == pytest.approx(a * b / (a + b), rel=1e-3)


def test_a_view_to_which_a_voxel_was_hidden_is_outweighed_by_one_that_saw_it():
    """Behind its surface a view measured an occlusion: with occluded_std_ratio r its variance
    grows by (r |d_sens|)^2, so between two surfaces the view that saw the space wins."""
    a, b = 0.2e-6, 4e-6  # a confident view of a near surface, a noisier one of a far one
    d1, d2 = 0.500, 0.506
    views = [_plane_view(d1, a), _plane_view(d2, b)]
    z_mid = {}
    for r in (0.0, 1.0, 2.0):
        fusion = PsdfFusion(sampling_std_voxels=0.0, occluded_std_ratio=r)
        voxels = fusion.integrate(views)
        z_cam = 0.5 - voxels.coords_world[:, 2]
        trunc = fusion.trunc_m
        both = (voxels.n_views == 2) & (np.abs(d1 - z_cam) < trunc - 1e-4)
        both &= np.abs(d2 - z_cam) < trunc - 1e-4
        s1 = a + (r * np.clip(z_cam - d1, 0.0, None)) ** 2
        s2 = b + (r * np.clip(z_cam - d2, 0.0, None)) ** 2
        want_d = ((d1 - z_cam) * s2 + (d2 - z_cam) * s1) / (s1 + s2)  # eq. 1
        assert both.sum() > 100
        assert np.allclose(voxels.mean_m[both], want_d[both], atol=2e-7), r
        assert np.allclose(voxels.variance_m2[both], (s1 * s2 / (s1 + s2))[both], rtol=1e-4), r
        # c: the weighted mean's variance under the sensor variances a and b alone.
        want_c = (a / s1**2 + b / s2**2) / (1 / s1 + 1 / s2) ** 2
        assert np.allclose(voxels.c_m2[both], want_c[both], rtol=1e-4), r
        # The voxels 2 and 4 mm behind the near surface, 4 and 2 mm before the far one.
        mid = both & (np.abs(z_cam - 0.503) < 1.1e-3)
        assert mid.sum() > 10
        z_mid[r] = voxels.mean_m[mid]
    assert np.all(z_mid[0.0] < -0.0015)  # the confident view's occlusion carves the space
    assert np.all(z_mid[1.0] > 0.0005)  # the view that saw it wins
    assert np.median(z_mid[2.0]) > np.median(z_mid[1.0])


def _sphere_rig_views(n_views: int, width_px: int = 320, height_px: int = 240):
    layout = SceneLayout()
    rig = CameraRig(n_views=n_views, width_px=width_px, height_px=height_px)
    radius = 0.03
    centre = np.array([*layout.tray_center_xy_m, layout.support_z_m + radius])
    return [sphere_view(c, centre, radius) for c in rig.cameras(layout)], centre, radius


def test_uncertainty_is_larger_where_the_sensor_variance_was():
    views, _, _ = _sphere_rig_views(1)
    view = views[0]
    w = view.camera.intrinsics.width_px
    left = np.arange(w)[None, :] < w // 2
    var = np.where(view.depth_m > 0, np.where(left, 4e-6, 1e-6), 0.0)
    fusion = PsdfFusion(weight_threshold=0.5)
    cloud = fusion.fuse([_with(view, depth_var_m2=var)])
    assert np.all(cloud.uncertainty > 0)
    K = view.camera.intrinsics.K
    T = invert(view.camera.T_world_cam)
    p_cam = cloud.points_world @ T[:3, :3].T + T[:3, 3]
    u = K[0, 0] * p_cam[:, 0] / p_cam[:, 2] + K[0, 2]
    c_left = cloud.uncertainty[u < w / 2 - 3]
    c_right = cloud.uncertainty[u > w / 2 + 3]
    assert len(c_left) > 30 and len(c_right) > 30
    # One view: c is the pixel's variance plus the sampling term, the same on both sides.
    sampling = (fusion.sampling_std_voxels * fusion.voxel_size_m) ** 2
    assert np.median(c_left) == pytest.approx(4e-6 + sampling, rel=0.02)
    assert np.median(c_right) == pytest.approx(1e-6 + sampling, rel=0.02)


def test_noisy_sphere_radius_and_uncertainty_follow_incidence():
    views, centre, radius = _sphere_rig_views(4)
    rng = np.random.default_rng(7)
    model = DepthNoiseModel()
    noisy = []
    for v in views:
        i = v.camera.intrinsics
        depth, var = apply_depth_noise(v.depth_m, i.fx_px, i.fy_px, i.cx_px, i.cy_px, model, rng)
        noisy.append(_with(v, depth_m=depth, mask=v.mask & (depth > 0), depth_var_m2=var))
    cloud = PsdfFusion().fuse(noisy)
    r = np.linalg.norm(cloud.points_world - centre, axis=1)
    assert abs(np.median(r) - radius) < 0.002
    # The best (smallest) incidence angle over the cameras facing each point: the fused
    # variance is dominated by that view, and eq. 9 grows with the angle.
    normals = (cloud.points_world - centre) / r[:, None]
    eyes = np.stack([v.camera.T_world_cam[:3, 3] for v in views])
    rays = eyes[None, :, :] - cloud.points_world[:, None, :]
    rays /= np.linalg.norm(rays, axis=2, keepdims=True)
    cos = np.einsum("nj,nkj->nk", normals, rays)
    theta_best = np.arccos(np.clip(cos.max(axis=1), -1.0, 1.0))
    facing = cos.max(axis=1) > 0
    rho = spearmanr(theta_best[facing], cloud.uncertainty[facing]).statistic
    assert rho > 0.7


def test_invalid_settings_name_the_key():
    with pytest.raises(ConfigError, match="fusion.voxel_size_m"):
        PsdfFusion(voxel_size_m=0.0)
    with pytest.raises(ConfigError, match="fusion.sampling_std_voxels"):
        PsdfFusion(sampling_std_voxels=-1.0)
    with pytest.raises(ConfigError, match="fusion.occluded_std_ratio"):
        PsdfFusion(occluded_std_ratio=-0.5)
    with pytest.raises(ConfigError, match="fusion.normal_refine_max_deg"):
        PsdfFusion(normal_refine_max_deg=120.0)


@pytest.mark.parametrize("name", FUSIONS)
def test_a_grid_above_the_memory_bound_is_refused_with_the_numbers(registry, name):
    views, _ = sphere_views()
    # One block is 80 KB; a 0.2 MB bound holds two.
    fusion = registry.create("fusion", name, {"max_grid_mb": 0.2, "block_count": 2}, "fusion")
    with pytest.raises(InputError, match=r"view 'view0' needs \d+ voxel blocks = \d+ MB.*0.2 MB"):
        fusion.fuse(views)
    with pytest.raises(ConfigError, match="fusion.max_grid_mb|fusion.block_count"):
        registry.create("fusion", name, {"max_grid_mb": 1.0, "block_count": 1000}, "fusion")


def test_psdf_ignores_zero_and_out_of_range_depth():
    """Pixels without a return (0) and beyond depth_max_m add nothing to the grid."""
    a, b = 1e-6, 1e-6
    views = [_plane_view(0.5, a), _plane_view(0.5, b)]
    fusion = PsdfFusion(sampling_std_voxels=0.0, depth_max_m=1.0)
    full = fusion.integrate(views)
    holed = []
    for v in views:
        d = v.depth_m.copy()
        d[:, :16] = 0.0  # no return on the left half
        d[:8, 16:] = 5.0  # beyond depth_max_m on a quarter
        holed.append(_with(v, depth_m=d, depth_var_m2=np.where(d > 0, a, 0.0)))
    part = fusion.integrate(holed)
    assert 0 < len(part.coords_world) < len(full.coords_world)
    assert np.allclose(part.c_m2[part.n_views == 2], a * b / (a + b), rtol=1e-5)
