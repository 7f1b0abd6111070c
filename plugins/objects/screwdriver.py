"""Screwdriver generator: a handle of revolution, a steel shaft and a flat or cross tip.

Build frame: the axis is +x from the handle's butt (x = 0) toward the tip; the screwdriver
lies on its side (handle and tip touch the tray). Ranges follow common hand screwdrivers
(ISO 2380 slotted and ISO 8764 PH0-PH3 sizes: handles 80-125 mm x 22-40 mm, blades
3-8 mm x 60-200 mm; stubby and precision drivers are not covered). Sources: docs/objects.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "screwdriver"
PART_NAMES = ("handle", "shaft", "tip")
PART_RGBA = {
    "handle": (0.85, 0.18, 0.12, 1.0),
    "shaft": (0.72, 0.74, 0.78, 1.0),
    "tip": (0.25, 0.25, 0.30, 1.0),
}
KEYPOINT_NAMES = ("handle_start", "handle_end", "tip")
KEYPOINT_LINKS = ((0, 1), (1, 2))


@dataclass(frozen=True)
class ScrewdriverParams:
    """Dimensions of one screwdriver (metres)."""

    handle_length_m: float
    handle_diameter_m: float
    handle_front_ratio: float  # ferrule diameter / handle diameter
    shaft_diameter_m: float
    shaft_length_m: float  # exposed blade, handle front to tip end
    tip_length_m: float
    handle_section: str
    handle_material: str
    tip_type: str


RANGES = {
    "handle_length_m": (0.080, 0.125),
    "handle_diameter_m": (0.022, 0.040),
    "handle_front_ratio": (0.55, 0.80),
    "shaft_diameter_m": (0.003, 0.008),
    "shaft_length_m": (0.060, 0.200),
    "tip_length_m": (0.006, 0.010),
}
CHOICES = {
    "handle_section": ("round", "fluted", "hex"),
    "handle_material": ("plastic", "wood"),
    "tip_type": ("flat", "cross"),
}
CANONICAL = {
    # slotted 6.5 x 100 with a fluted plastic handle (Wera Kraftform-like)
    "canonical_0": ScrewdriverParams(
        0.100, 0.030, 0.65, 0.0065, 0.100, 0.008, "fluted", "plastic", "flat"
    ),  # fmt: skip
    # PH2 x 100 with a hexagonal anti-roll handle
    "canonical_1": ScrewdriverParams(
        0.110, 0.033, 0.70, 0.006, 0.100, 0.007, "hex", "plastic", "cross"
    ),  # fmt: skip
    # long thin slotted 4 x 150 with a round wooden handle
    "canonical_2": ScrewdriverParams(
        0.092, 0.026, 0.60, 0.0045, 0.150, 0.006, "round", "wood", "flat"
    ),  # fmt: skip
}


def _section(kind: str) -> np.ndarray:
    """Unit handle cross-section (max radius 1), a flat or a pair of lobes facing down."""
    seg = 36
    t = -np.pi / 2 + np.pi / seg + 2 * np.pi * np.arange(seg) / seg
    phi = t + np.pi / 2
    if kind == "round":
        r = np.ones(seg)
    elif kind == "fluted":
        r = 1.0 - 0.07 * (0.5 - 0.5 * np.cos(6 * phi))
    else:  # hex, flat at the bottom, slightly rounded corners
        wrapped = (phi + np.pi / 6) % (np.pi / 3) - np.pi / 6
        r = 0.85 * np.cos(np.pi / 6) / np.cos(wrapped) + 0.15
        r /= r.max()
    return np.stack([r * np.cos(t), r * np.sin(t)], 1)


def build(p: ScrewdriverParams, instance: str) -> ObjectModel:
    """Screwdriver from parameters (see module doc for the frame)."""
    L, R = p.handle_length_m, p.handle_diameter_m / 2
    u = np.linspace(0.0, 1.0, 24)
    # butt dome (first 10 %), full diameter in the palm area, taper to the ferrule
    f = np.where(
        u < 0.1,
        0.80 + 0.20 * np.sqrt(np.clip(u / 0.1, 0, 1) * (2 - np.clip(u / 0.1, 0, 1))),
        np.where(
            u < 0.65,
            1.0,
            1.0 - (1.0 - p.handle_front_ratio) * (np.clip(u - 0.65, 0, None) / 0.35) ** 1.5,
        ),
    )
    handle = mg.lathe(np.stack([u * L, f * R], 1), section=_section(p.handle_section))
    rs = p.shaft_diameter_m / 2
    x_tip_start = L + p.shaft_length_m - p.tip_length_m
    x_end = L + p.shaft_length_m
    insert = min(0.03, 0.5 * L)  # blade runs into the handle (hidden, counts for mass)
    shaft = mg.lathe([(L - insert, rs), (x_tip_start, rs)], segments=16)
    ring = np.concatenate([np.full((16, 1), x_tip_start), mg.circle(rs, 16)], 1)
    if p.tip_type == "flat":
        # blade ground to ~0.18 x diameter thick, slightly wider than the shaft (ISO 2380)
        w, th = 1.1 * rs, 0.09 * p.shaft_diameter_m
        end = np.array([[x_end, sy * w, sz * th] for sy in (-1, 1) for sz in (-1, 1)])
    else:
        # cross tip: cone to a blunt point (PH profile simplified)
        a = np.arange(8) * np.pi / 4
        end = np.stack([np.full(8, x_end), 0.25 * rs * np.cos(a), 0.25 * rs * np.sin(a)], 1)
    tip = mg.hull_of(np.concatenate([ring, end]))
    parts = [
        mg.PartSolid("shaft", shaft, "steel"),
        mg.PartSolid("tip", tip, "steel"),
        mg.PartSolid("handle", handle, p.handle_material),
    ]
    keypoints = {
        "handle_start": (0.0, 0.0, 0.0),
        "handle_end": (L, 0.0, 0.0),
        "tip": (x_end, 0.0, 0.0),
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
    )


def make_screwdriver(
    *, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0
) -> ObjectModel:
    """A screwdriver: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: handle_start (butt end), handle_end (where the shaft leaves the handle), tip.
    Parts: handle, shaft, tip.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        ScrewdriverParams,
        class_name=CLASS,
        instance=instance,
        seed=seed,
        canonical=CANONICAL,
        ranges=RANGES,
        choices=CHOICES,
    )
    return mg.scaled(build(p, name), s)
