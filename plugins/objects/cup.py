"""Cup generator: a hollow, slightly tapered ceramic body with a handle loop.

Build frame: z up along the cup's axis, bottom at z = 0, handle toward +x. The cup stands
upright. Ranges follow common mugs and cups (60-125 mm tall, 60-100 mm across, from espresso
cups to 15 oz mugs; 2.5-3.5 mm porcelain to 4-7 mm stoneware walls; an 11 oz mug is about
95 x 82 mm). Sources of the dimensions: docs/objects.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "cup"
PART_NAMES = ("body", "rim", "cup_handle")
PART_RGBA = {
    "body": (0.93, 0.91, 0.86, 1.0),
    "rim": (0.20, 0.45, 0.85, 1.0),
    "cup_handle": (0.95, 0.60, 0.15, 1.0),
}
KEYPOINT_NAMES = ("top", "bottom", "handle")
KEYPOINT_LINKS = ((0, 1), (0, 2), (1, 2))
RIM_BAND_M = 0.010  # the outlet: the top 10 mm of the wall, inside and out, and the lip


@dataclass(frozen=True)
class CupParams:
    """Dimensions of one cup (metres)."""

    height_m: float
    top_diameter_m: float
    bottom_ratio: float  # bottom diameter / top diameter (taper)
    wall_thickness_m: float
    bottom_thickness_m: float
    handle_reach_m: float  # how far the handle's outer side stands off the wall
    handle_width_m: float  # handle section across (along y)
    handle_thickness_m: float  # handle section radial
    handle_design: str


RANGES = {
    "height_m": (0.060, 0.125),
    "top_diameter_m": (0.060, 0.100),
    "bottom_ratio": (0.78, 1.0),
    "wall_thickness_m": (0.0025, 0.007),
    "bottom_thickness_m": (0.005, 0.010),
    "handle_reach_m": (0.020, 0.035),
    "handle_width_m": (0.008, 0.016),
    "handle_thickness_m": (0.005, 0.009),
}
CHOICES = {"handle_design": ("loop", "d", "ear")}
CANONICAL = {
    # straight 330 ml stoneware mug with a D handle
    "canonical_0": CupParams(0.095, 0.082, 1.0, 0.005, 0.008, 0.028, 0.012, 0.007, "d"),
    # tapered coffee cup with an oval loop handle
    "canonical_1": CupParams(0.085, 0.085, 0.80, 0.004, 0.007, 0.025, 0.010, 0.006, "loop"),
    # tall narrow mug with a small ear handle
    "canonical_2": CupParams(0.115, 0.072, 0.92, 0.006, 0.009, 0.022, 0.014, 0.008, "ear"),
}


def _handle_path(p: CupParams, r_out: float, r_bot_out: float) -> tuple[np.ndarray, np.ndarray]:
    """Handle centreline (x-z plane) and its outermost point (the handle keypoint)."""
    H = p.height_m

    def wall_x(z: float) -> float:
        return r_bot_out + (r_out - r_bot_out) * z / H

    if p.handle_design == "ear":
        z_top, z_bot = 0.80 * H, 0.45 * H
    else:
        z_top, z_bot = 0.85 * H, 0.22 * H
    x_t, x_b = wall_x(z_top), wall_x(z_bot)
    inset = 0.6 * p.wall_thickness_m
    reach = p.handle_reach_m
    if p.handle_design == "d":
        rc = min(0.45 * reach, 0.3 * (z_top - z_bot), 0.012)
        x_out = max(x_t, x_b) + reach
        pts = [(x_t - inset, z_top), (x_t, z_top)]
        pts += [(x, z_top) for x in np.linspace(x_t, x_out - rc, 6)[1:]]
        a = np.linspace(np.pi / 2, 0, 7)[1:]
        pts += list(zip(x_out - rc + rc * np.cos(a), z_top - rc + rc * np.sin(a), strict=True))
        pts += [(x_out, z) for z in np.linspace(z_top - rc, z_bot + rc, 8)[1:]]
        a = np.linspace(0, -np.pi / 2, 7)[1:]
        pts += list(zip(x_out - rc + rc * np.cos(a), z_bot + rc + rc * np.sin(a), strict=True))
        pts += [(x, z_bot) for x in np.linspace(x_out - rc, x_b, 6)[1:]]
        pts += [(x_b - inset, z_bot)]
        path = np.array(pts)
        key = np.array([x_out, 0.5 * (z_top + z_bot)])
    else:
        th = np.linspace(np.pi / 2, -np.pi / 2, 25)
        s = (1 - np.sin(th)) / 2
        b = 0.5 * (z_top - z_bot)
        x = x_t + (x_b - x_t) * s + reach * np.cos(th)
        z = 0.5 * (z_top + z_bot) + b * np.sin(th)
        path = np.concatenate([[(x_t - inset, z_top)], np.stack([x, z], 1), [(x_b - inset, z_bot)]])
        key = np.array([0.5 * (x_t + x_b) + reach, 0.5 * (z_top + z_bot)])
    # drop repeated points (zero-length tangents)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-6])
    path = path[keep]
    return np.stack([path[:, 0], np.zeros(len(path)), path[:, 1]], 1), np.array(
        [key[0], 0.0, key[1]]
    )


def build(p: CupParams, instance: str) -> ObjectModel:
    """Cup from parameters (see module doc for the frame)."""
    H = p.height_m
    r_out = p.top_diameter_m / 2
    r_bot_out = r_out * p.bottom_ratio
    t = p.wall_thickness_m
    seg = 48
    zs = np.unique(np.concatenate([np.linspace(0, H, 12), [H - RIM_BAND_M]]))
    outer = mg.lathe(np.stack([zs, r_bot_out + (r_out - r_bot_out) * zs / H], 1), seg, axis="z")
    zi = np.unique(np.concatenate([np.linspace(p.bottom_thickness_m, H + 0.002, 10),
                                   [H - RIM_BAND_M]]))  # fmt: skip
    r_in = r_bot_out + (r_out - r_bot_out) * zi / H - t
    inner = mg.lathe(np.stack([zi, r_in], 1), seg, axis="z")
    body = outer - inner

    # collision: 24 wall staves + the bottom slab (the cavity stays open)
    n_staves = 24
    hulls = []
    for k in range(n_staves):
        a = 2 * np.pi * np.array([k, k + 0.5, k + 1]) / n_staves
        pts = []
        for z in (0.0, H):
            ro = r_bot_out + (r_out - r_bot_out) * z / H
            for ang in a:
                pts.append((ro * np.cos(ang), ro * np.sin(ang), z))
            for ang in a[[0, 2]]:
                pts.append(((ro - t) * np.cos(ang), (ro - t) * np.sin(ang), z))
        hulls.append(np.array(pts))
    disc = mg.circle(r_bot_out, 24)
    zb = p.bottom_thickness_m
    hulls.append(np.concatenate([np.c_[disc, np.zeros(24)], np.c_[disc, np.full(24, zb)]]))

    path, key = _handle_path(p, r_out, r_bot_out)
    section = mg.ellipse(p.handle_width_m / 2, p.handle_thickness_m / 2, 16)
    handle = mg.sweep(path, section, side=(0.0, 1.0, 0.0))
    rings = mg.sweep_rings(path, section, side=(0.0, 1.0, 0.0))
    handle_hulls = mg.segment_hulls(rings, 8)

    def relabel(V: np.ndarray, F: np.ndarray, labels: np.ndarray) -> np.ndarray:
        body_i, rim_i = PART_NAMES.index("body"), PART_NAMES.index("rim")
        zc = V[F].mean(1)[:, 2]
        out = labels.copy()
        out[(labels == body_i) & (zc > H - RIM_BAND_M)] = rim_i
        return out

    parts = [
        mg.PartSolid("body", body, "ceramic", hulls),
        mg.PartSolid("cup_handle", handle, "ceramic", handle_hulls),
    ]
    keypoints = {"top": (0.0, 0.0, H), "bottom": (0.0, 0.0, 0.0), "handle": key}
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
        max_tilt_deg=1.0,
        relabel=relabel,
        recenter_xy=False,
    )


def make_cup(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """A cup: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: top (centre of the opening, on the axis at rim height), bottom (centre of the
    base), handle (middle of the handle's outer side). Parts: body, rim, cup_handle.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        CupParams,
        class_name=CLASS,
        instance=instance,
        seed=seed,
        canonical=CANONICAL,
        ranges=RANGES,
        choices=CHOICES,
    )
    return mg.scaled(build(p, name), s)
