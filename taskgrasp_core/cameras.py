"""The predefined camera rig: views from fixed poses around the tray (paper: 4 views)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from taskgrasp_core.geometry import look_at
from taskgrasp_core.types import CameraIntrinsics, CameraSpec, SceneLayout
from taskgrasp_core.validation import Range, check_fields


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

    # Image sizes are bounded by memory: each view holds RGB, depth, variance and mask
    # (about 30 B per pixel), so 64 views of 4096 x 4096 would be 32 GB.
    n_views: Annotated[int, Range(1, 64)] = 4
    width_px: Annotated[int, Range(16, 4096)] = 640
    height_px: Annotated[int, Range(16, 4096)] = 360
    hfov_deg: Annotated[float, Range(0.0, 180.0, low_open=True, high_open=True)] = 65.0
    radius_m: Annotated[float, Range(0.0, 5.0, low_open=True)] = 0.38
    height_m: Annotated[float, Range(0.0, 5.0, low_open=True)] = 0.42
    first_azimuth_deg: Annotated[float, Range(-360.0, 360.0)] = 45.0
    target_height_m: Annotated[float, Range(-1.0, 1.0)] = 0.02

    def __post_init__(self) -> None:
        check_fields(self, "cameras")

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
