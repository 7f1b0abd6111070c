"""The predefined camera rig: views from fixed poses around the tray (paper: 4 views)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.geometry import look_at
from taskgrasp_core.types import CameraIntrinsics, CameraSpec, SceneLayout


@dataclass(frozen=True)
class CameraRig:
    """Cameras on a circle around the tray centre, all looking at one target point.

    Attributes:
        n_views: number of views (the paper uses 4).
        width_px, height_px: rendered image size. The D415 streams 1280x720; rendering at
            a lower size keeps the same HFOV, so the focal length scales with the width.
        hfov_deg: horizontal field of view (65 for the D415).
        radius_m: horizontal distance of each camera from the tray centre.
        height_m: camera height above the support surface.
        first_azimuth_deg: azimuth of the first camera about world z, measured from +x.
        target_height_m: height above the support surface of the point the cameras look at.
    """

    n_views: int = 4
    width_px: int = 640
    height_px: int = 360
    hfov_deg: float = 65.0
    radius_m: float = 0.38
    height_m: float = 0.42
    first_azimuth_deg: float = 45.0
    target_height_m: float = 0.02

    def __post_init__(self) -> None:
        if self.n_views < 1:
            raise ConfigError(f"cameras.n_views: expected >= 1, got {self.n_views}")
        if not 0 < self.hfov_deg < 180:
            raise ConfigError(f"cameras.hfov_deg: expected in (0, 180), got {self.hfov_deg}")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics shared by all cameras of the rig (eq. 8 focal length)."""
        return CameraIntrinsics.from_hfov(
            self.width_px, self.height_px, math.radians(self.hfov_deg)
        )

    def cameras(self, layout: SceneLayout) -> tuple[CameraSpec, ...]:
        """The rig's cameras for a scene layout, named ``view0`` ... ``view{n-1}``."""
        cx, cy = layout.tray_center_xy_m
        target = np.array([cx, cy, layout.support_z_m + self.target_height_m])
        out = []
        for i in range(self.n_views):
            a = math.radians(self.first_azimuth_deg + 360.0 * i / self.n_views)
            eye = np.array(
                [
                    cx + self.radius_m * math.cos(a),
                    cy + self.radius_m * math.sin(a),
                    layout.support_z_m + self.height_m,
                ]
            )
            out.append(CameraSpec(f"view{i}", self.intrinsics, look_at(eye, target)))
        return tuple(out)

    def overview(self, layout: SceneLayout) -> CameraSpec:
        """A wider camera for the scene picture: beside the tray, seeing robot and object."""
        cx, cy = layout.tray_center_xy_m
        eye = np.array([cx + 0.55, cy - 0.75, layout.support_z_m + 0.55])
        target = np.array([cx - 0.1, cy, layout.support_z_m + 0.12])
        intr = CameraIntrinsics.from_hfov(960, 720, math.radians(60.0))
        return CameraSpec("overview", intr, look_at(eye, target))
