"""PyBullet rendering of one camera: OpenGL matrices from OpenCV intrinsics, ideal RGB-D.

The noise and the loop over cameras are shared
(:func:`~taskgrasp_plugins.simulators.rendering.render_views`). PyBullet's view and projection
matrices are OpenGL column-major; its depth buffer is non-linear in ``[0, 1]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert
from taskgrasp_core.types import CameraSpec
from taskgrasp_plugins.simulators.pybullet_scene import PybulletClient
from taskgrasp_plugins.simulators.rendering import IdealRender


def gl_matrices(cam: CameraSpec, znear_m: float, zfar_m: float) -> tuple[list[float], list[float]]:
    """OpenGL view and projection matrices (column-major) for an OpenCV camera.

    View: the OpenGL camera looks down -z with y up, i.e. the OpenCV axes with y and z
    flipped. Projection: the exact pinhole intrinsics, principal point included, with the
    OpenCV convention that pixel centres lie on integer coordinates.
    """
    T_world_gl = cam.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0])
    view = invert(T_world_gl)
    k = cam.intrinsics
    w, h, n, f = k.width_px, k.height_px, znear_m, zfar_m
    proj = np.zeros((4, 4))
    proj[0, 0] = 2.0 * k.fx_px / w
    proj[0, 2] = 1.0 - (2.0 * k.cx_px + 1.0) / w
    proj[1, 1] = 2.0 * k.fy_px / h
    proj[1, 2] = (2.0 * k.cy_px + 1.0) / h - 1.0
    proj[2, 2] = -(f + n) / (f - n)
    proj[2, 3] = -2.0 * f * n / (f - n)
    proj[3, 2] = -1.0
    return view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist()


def render_ideal(
    client: PybulletClient, cam: CameraSpec, znear_m: float, zfar_m: float, object_id: int
) -> IdealRender:
    """RGB, noise-free depth along the optical axis (0 = no return) and the object's mask."""
    view, proj = gl_matrices(cam, znear_m, zfar_m)
    k = cam.intrinsics
    _, _, rgba, zbuf, seg = client.call(
        "getCameraImage",
        k.width_px,
        k.height_px,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=client.p.ER_TINY_RENDERER,
        shadow=0,
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(k.height_px, k.width_px, 4)[..., :3]
    z = np.asarray(zbuf, dtype=np.float64).reshape(k.height_px, k.width_px)
    seg_ids = np.asarray(seg, dtype=np.int64).reshape(k.height_px, k.width_px)
    n, f = znear_m, zfar_m
    depth: NDArray[np.float64] = f * n / (f - (f - n) * z)
    depth = np.where((seg_ids >= 0) & (z < 1.0), depth, 0.0)
    return np.ascontiguousarray(rgb), depth, seg_ids == object_id
