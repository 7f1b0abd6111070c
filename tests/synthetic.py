"""Small synthetic scenes made in the tests: analytic depth images of spheres."""

from __future__ import annotations

import numpy as np

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.types import CameraSpec, RGBDView, SceneLayout


def sphere_view(camera: CameraSpec, center: np.ndarray, radius_m: float) -> RGBDView:
    """Exact ray-cast depth (along the optical axis) of a sphere; mask = sphere pixels."""
    intr = camera.intrinsics
    u, v = np.meshgrid(np.arange(intr.width_px), np.arange(intr.height_px))
    rays_cam = np.stack(
        [(u - intr.cx_px) / intr.fx_px, (v - intr.cy_px) / intr.fy_px, np.ones_like(u, float)],
        axis=-1,
    )
    R = camera.T_world_cam[:3, :3]
    eye = camera.T_world_cam[:3, 3]
    d_world = rays_cam @ R.T  # not unit: z-component in camera is 1
    oc = eye - center
    a = np.sum(d_world * d_world, axis=-1)
    b = 2 * np.sum(d_world * oc, axis=-1)
    c = oc @ oc - radius_m**2
    disc = b * b - 4 * a * c
    hit = disc > 0
    t = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
    depth = np.where(hit & (t > 0), t, 0.0)  # t is the camera-z depth because ray z = 1
    rgb = np.zeros((intr.height_px, intr.width_px, 3), np.uint8)
    rgb[hit] = (200, 120, 40)
    return RGBDView(camera, rgb, depth, depth > 0, np.where(depth > 0, 1e-6, 0.0))


def sphere_views(radius_m: float = 0.03, n_views: int = 4) -> tuple[list[RGBDView], np.ndarray]:
    """Views of a sphere resting on the tray from the default rig (small images)."""
    layout = SceneLayout()
    rig = CameraRig(n_views=n_views, width_px=160, height_px=120)
    center = np.array([*layout.tray_center_xy_m, layout.support_z_m + radius_m])
    return [sphere_view(c, center, radius_m) for c in rig.cameras(layout)], center
