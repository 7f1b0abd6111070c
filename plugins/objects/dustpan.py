"""Dustpan generator: a flat pan with back and side walls, a thin front lip, and a handle.

Build frame: +x from the handle's butt (x = 0) toward the pan's front lip; the pan's floor
rests on the tray and the handle sticks out backwards from the top of the back wall. Ranges
follow household dustpans (pans 200-300 mm wide, 180-260 mm deep; handles 80-160 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "dustpan"
PART_NAMES = ("handle", "pan", "lip")
PART_RGBA = {
    "handle": (0.20, 0.55, 0.30, 1.0),
    "pan": (0.35, 0.75, 0.45, 1.0),
    "lip": (0.90, 0.85, 0.25, 1.0),
}
KEYPOINT_NAMES = ("handle_start", "handle_end")  # paper: one at each end of the handle
KEYPOINT_LINKS = ((0, 1),)
LIP_DEPTH_M = 0.020  # the front strip that meets the floor (the working edge)


@dataclass(frozen=True)
class DustpanParams:
    """Dimensions of one dustpan (metres)."""

    pan_width_m: float
    pan_depth_m: float  # back wall to the front lip
    back_height_m: float
    front_height_m: float  # side walls slope from back_height_m down to this at the front
    wall_thickness_m: float
    handle_length_m: float
    handle_diameter_m: float
    handle_rise_m: float  # butt height above the handle root
    handle_material: str


RANGES = {
    "pan_width_m": (0.200, 0.300),
    "pan_depth_m": (0.180, 0.260),
    "back_height_m": (0.045, 0.080),
    "front_height_m": (0.008, 0.020),
    "wall_thickness_m": (0.0015, 0.0035),
    "handle_length_m": (0.080, 0.160),
    "handle_diameter_m": (0.020, 0.030),
    "handle_rise_m": (0.0, 0.030),
}
CHOICES = {"handle_material": ("polypropylene",)}
CANONICAL = {
    "canonical_0": DustpanParams(
        0.240, 0.220, 0.060, 0.012, 0.0028, 0.120, 0.025, 0.015, "polypropylene"
    ),  # fmt: skip
    "canonical_1": DustpanParams(
        0.290, 0.250, 0.075, 0.018, 0.0030, 0.090, 0.028, 0.0, "polypropylene"
    ),  # fmt: skip
    "canonical_2": DustpanParams(
        0.210, 0.190, 0.050, 0.010, 0.0025, 0.150, 0.022, 0.028, "polypropylene"
    ),  # fmt: skip
}


def build(p: DustpanParams, instance: str) -> ObjectModel:
    """Dustpan from parameters (see module doc for the frame)."""
    x0 = p.handle_length_m  # back wall's outer face
    D, W, t = p.pan_depth_m, p.pan_width_m, p.wall_thickness_m
    x_lip = x0 + D - LIP_DEPTH_M
    floor = mg.box((x_lip - x0, W, t), (0.5 * (x0 + x_lip), 0, t / 2))
    # lip: wedge thinning from the floor's thickness to 0.8 mm at the front edge
    lip_pts = [
        (x, y, z)
        for x, z_top in ((x_lip, t), (x0 + D, 0.0008))
        for y in (-W / 2, W / 2)
        for z in (0.0, z_top)
    ]
    lip = mg.hull_of(lip_pts)
    back = mg.box((t, W, p.back_height_m), (x0 + t / 2, 0, p.back_height_m / 2))
    sides = []
    for sy in (-1, 1):
        y_out, y_in = sy * W / 2, sy * (W / 2 - t)
        pts = [
            (x, y, z)
            for y in (y_out, y_in)
            for x, zt in ((x0, p.back_height_m), (x_lip, p.front_height_m))
            for z in (0.0, zt)
        ]
        sides.append(mg.hull_of(pts))
    u = np.linspace(0, 1, 10)
    z_root = p.back_height_m - 0.6 * p.handle_diameter_m
    x = u * (x0 + 0.010)  # runs 10 mm into the back wall
    z = z_root + p.handle_rise_m * (1 - np.clip(x / x0, 0, 1)) ** 1.5
    path = np.stack([x, np.zeros_like(u), z], 1)
    sec = mg.superellipse(p.handle_diameter_m / 2, 0.42 * p.handle_diameter_m, 2.2, 24)
    handle = mg.sweep(path, sec, side=(0, 1, 0))
    hh = mg.segment_hulls(mg.sweep_rings(path, sec, side=(0, 1, 0)), 2)
    mat = p.handle_material
    parts = [
        mg.PartSolid("pan", floor, mat),
        mg.PartSolid("pan", back, mat),
        *(mg.PartSolid("pan", s, mat) for s in sides),
        mg.PartSolid("lip", lip, mat),
        mg.PartSolid("handle", handle, mat, hh),
    ]
    keypoints = {"handle_start": path[0], "handle_end": (x0, 0.0, z_root)}
    return mg.assemble(
        class_name=CLASS,
        instance=instance,
        parts=parts,
        part_names=PART_NAMES,
        part_rgba=PART_RGBA,
        keypoints=keypoints,
        keypoint_names=KEYPOINT_NAMES,
        keypoint_links=KEYPOINT_LINKS,
        down=(0.0, 0.0, -1.0),
        max_tilt_deg=2.0,
    )


def make_dustpan(
    *, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0
) -> ObjectModel:
    """A dustpan: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: handle_start (butt), handle_end (where the handle meets the back wall).
    Parts: handle, pan, lip.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        DustpanParams, class_name=CLASS, instance=instance, seed=seed, canonical=CANONICAL,
        ranges=RANGES, choices=CHOICES,
    )  # fmt: skip
    return mg.scaled(build(p, name), s)
