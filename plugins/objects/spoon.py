"""Spoon generator: an ellipsoidal bowl shell and a handle that arches up from the table.

Build frame: +x from the handle's butt (x = 0) to the bowl's tip; the bowl opens upward and
the spoon rests on the bowl's underside and the handle's end. Seen from the side, a real spoon
lying bowl-up is not flat: the handle's end lies on the table, the handle rises toward the neck
to its highest point (the "drop" between handle and bowl of flatware design) and the neck
falls to the bowl's rim. Ranges cover dessert, table and serving spoons (overall 135-250 mm;
bowls 40-80 x 25-50 mm, 6-13 mm deep; 1.5-3.5 mm stainless; the handle's apex 4-18 mm above
the rim). Sources of the dimensions: docs/objects.md.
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
    apex_rise_m: float  # the handle's highest centreline point above the bowl's rim
    apex_fraction: float  # where that point is, as a fraction of handle_length_m from the butt
    bowl_length_m: float
    bowl_width_m: float
    bowl_depth_m: float


RANGES = {
    "handle_length_m": (0.095, 0.170),
    "handle_end_width_m": (0.015, 0.030),
    "handle_neck_width_m": (0.005, 0.011),
    "thickness_m": (0.0015, 0.0035),
    "apex_rise_m": (0.004, 0.018),
    "apex_fraction": (0.60, 0.85),
    "bowl_length_m": (0.040, 0.080),
    "bowl_width_m": (0.025, 0.050),
    "bowl_depth_m": (0.006, 0.013),
}
CHOICES: dict[str, tuple[str, ...]] = {}
CANONICAL = {
    # table spoon, 183 mm overall (the handle's apex 17 mm above the table)
    "canonical_0": SpoonParams(0.125, 0.022, 0.008, 0.0025, 0.008, 0.75, 0.058, 0.038, 0.009),
    # dessert spoon, 145 mm (a flatter handle: apex 12 mm)
    "canonical_1": SpoonParams(0.100, 0.018, 0.007, 0.002, 0.005, 0.70, 0.045, 0.030, 0.007),
    # serving spoon, 223 mm (apex 23 mm)
    "canonical_2": SpoonParams(0.155, 0.026, 0.009, 0.003, 0.012, 0.78, 0.068, 0.044, 0.011),
}


def _smoothstep(s: np.ndarray) -> np.ndarray:
    return 3 * s**2 - 2 * s**3


def handle_profile_z(p: SpoonParams, u: np.ndarray) -> np.ndarray:
    """Height of the handle's centreline at ``u`` in [0, 1] (butt to neck), metres.

    The butt lies on the table (z = t/2, level), the centreline rises smoothly to
    ``bowl_depth_m + apex_rise_m`` at ``apex_fraction`` (level there) and falls to the rim
    (z = depth - t/2) at the neck: the side profile of flatware lying bowl-up.
    """
    t, c = p.thickness_m, p.bowl_depth_m
    z_end, z_apex, z_neck = t / 2, c + p.apex_rise_m, c - t / 2
    ua = p.apex_fraction
    rise = z_end + (z_apex - z_end) * _smoothstep(np.clip(u / ua, 0, 1))
    fall = z_apex + (z_neck - z_apex) * _smoothstep(np.clip((u - ua) / (1 - ua), 0, 1))
    return np.where(u <= ua, rise, fall)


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
    # handle: from the butt (x = 0) to the bowl's rim at the neck, arching over the table
    u = np.linspace(0, 1, 32)
    x = u * (p.handle_length_m + 0.004)
    z = handle_profile_z(p, u)
    path = np.stack([x, np.zeros_like(u), z], 1)
    w = p.handle_end_width_m + (p.handle_neck_width_m - p.handle_end_width_m) * u**0.8
    secs = [mg.superellipse(wi / 2, t / 2, 2.5, 20) for wi in w]
    handle = mg.sweep(path, secs, side=(0, 1, 0))
    # 8 pieces: the hull of a longer piece of the arch would fill the space under it
    hh = mg.segment_hulls(mg.sweep_rings(path, secs, side=(0, 1, 0)), 8)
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
