"""Spoon generator: a thin curved handle and an ellipsoidal bowl shell.

Build frame: +x from the handle's butt (x = 0) to the bowl's tip; the bowl opens upward and
the spoon rests on the bowl's underside and the handle's end. Ranges follow table and serving
spoons (overall 150-230 mm; bowls 40-70 mm x 25-45 mm, 6-12 mm deep; 1.2-2.5 mm stainless).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "spoon"
PART_NAMES = ("handle", "bowl")
PART_RGBA = {"handle": (0.60, 0.62, 0.70, 1.0), "bowl": (0.30, 0.55, 0.85, 1.0)}
# handle_start / handle_end as for the screwdriver; the third keypoint is the bowl's tip (the
# working end), so the screwdriver's {handle_start, handle_end, tip} skeleton carries over.
KEYPOINT_NAMES = ("handle_start", "handle_end", "tip")
KEYPOINT_LINKS = ((0, 1), (1, 2))


@dataclass(frozen=True)
class SpoonParams:
    """Dimensions of one spoon (metres)."""

    handle_length_m: float
    handle_end_width_m: float
    handle_neck_width_m: float
    thickness_m: float
    handle_curvature: float  # 0 straight .. 1 strongly bowed handle
    bowl_length_m: float
    bowl_width_m: float
    bowl_depth_m: float


RANGES = {
    "handle_length_m": (0.100, 0.160),
    "handle_end_width_m": (0.015, 0.028),
    "handle_neck_width_m": (0.006, 0.010),
    "thickness_m": (0.0015, 0.0025),
    "handle_curvature": (0.0, 1.0),
    "bowl_length_m": (0.040, 0.070),
    "bowl_width_m": (0.025, 0.045),
    "bowl_depth_m": (0.006, 0.012),
}
CHOICES: dict[str, tuple[str, ...]] = {}
CANONICAL = {
    "canonical_0": SpoonParams(0.125, 0.022, 0.008, 0.002, 0.4, 0.058, 0.038, 0.009),  # table
    "canonical_1": SpoonParams(0.100, 0.018, 0.007, 0.0018, 0.2, 0.045, 0.030, 0.007),  # dessert
    "canonical_2": SpoonParams(0.155, 0.026, 0.009, 0.0025, 0.7, 0.068, 0.044, 0.011),  # serving
}


def build(p: SpoonParams, instance: str) -> ObjectModel:
    """Spoon from parameters (see module doc for the frame)."""
    a, b, c, t = p.bowl_length_m / 2, p.bowl_width_m / 2, p.bowl_depth_m, p.thickness_m
    xc = p.handle_length_m + a  # bowl centre; rim plane at z = c, bottom at z = 0
    outer = mg.m3d.Manifold.sphere(1.0, 48).scale([a, b, c]).translate([xc, 0, c])
    inner = mg.m3d.Manifold.sphere(1.0, 48).scale([a - t, b - t, c - t]).translate([xc, 0, c])
    cut = mg.box((4 * a, 4 * b, 2 * c), (xc, 0, 2 * c))
    bowl = outer - inner - cut
    # collision: 8 sectors x 2 bands of the shell, each hull of its outer and inner points
    hulls = []
    for k in range(8):
        us = 2 * np.pi * (k + np.linspace(0, 1, 3)) / 8
        for v0, v1 in ((0.0, 0.9), (0.9, np.pi / 2)):
            vs = np.linspace(v0, v1, 3)
            uu, vv = np.meshgrid(us, vs)
            pts = []
            for aa, bb, cc in ((a, b, c), (a - t, b - t, c - t)):
                pts.append(np.stack([xc + aa * np.sin(vv) * np.cos(uu),
                                     bb * np.sin(vv) * np.sin(uu),
                                     c - cc * np.cos(vv)], -1).reshape(-1, 3))  # fmt: skip
            hulls.append(np.concatenate(pts))
    # handle: from the butt (x = 0) into the bowl's rim at the neck, bowed up by curvature
    u = np.linspace(0, 1, 24)
    x = u * (p.handle_length_m + 0.004)
    z_end, z_neck = t / 2, c - t / 2
    z = z_end + (z_neck - z_end) * u**1.5 + 0.010 * p.handle_curvature * np.sin(np.pi * u)
    path = np.stack([x, np.zeros_like(u), z], 1)
    w = p.handle_end_width_m + (p.handle_neck_width_m - p.handle_end_width_m) * u**0.8
    secs = [mg.superellipse(wi / 2, t / 2, 2.5, 20) for wi in w]
    handle = mg.sweep(path, secs, side=(0, 1, 0))
    hh = mg.segment_hulls(mg.sweep_rings(path, secs, side=(0, 1, 0)), 4)
    parts = [
        mg.PartSolid("bowl", bowl, "stainless", hulls),
        mg.PartSolid("handle", handle, "stainless", hh),
    ]
    keypoints = {
        "handle_start": path[0],
        "handle_end": (p.handle_length_m, 0.0, float(np.interp(p.handle_length_m, x, z))),
        "tip": (xc + a - t / 2, 0.0, c - 0.0005),
    }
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
        max_tilt_deg=30.0,
    )


def make_spoon(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """A spoon: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: handle_start (butt), handle_end (the neck, where the handle meets the bowl),
    tip (the bowl's far end). Parts: handle, bowl.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        SpoonParams, class_name=CLASS, instance=instance, seed=seed, canonical=CANONICAL,
        ranges=RANGES, choices=CHOICES,
    )  # fmt: skip
    return mg.scaled(build(p, name), s)
