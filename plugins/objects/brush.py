"""Brush generator: a hand brush (wooden block with a bristle pad and an in-line handle).

Build frame: +x from the handle's butt (x = 0) to the far end of the block; the bristles point
down (-z) and the brush rests on them, the handle held clear of the tray. Ranges follow
household hand brushes (blocks 90-160 mm x 35-55 mm, bristles 25-50 mm, handles 100-180 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "brush"
PART_NAMES = ("handle", "block", "bristles")
PART_RGBA = {
    "handle": (0.75, 0.55, 0.30, 1.0),
    "block": (0.55, 0.38, 0.20, 1.0),
    "bristles": (0.15, 0.15, 0.15, 1.0),
}
KEYPOINT_NAMES = ("handle_start", "handle_end")  # paper: one at each end of the handle
KEYPOINT_LINKS = ((0, 1),)


@dataclass(frozen=True)
class BrushParams:
    """Dimensions of one brush (metres)."""

    handle_length_m: float  # butt to the block
    handle_width_m: float
    handle_thickness_m: float
    handle_rise_m: float  # how far the butt curves up above the block's mid-plane
    block_length_m: float
    block_width_m: float
    block_thickness_m: float
    bristle_length_m: float
    handle_material: str


RANGES = {
    "handle_length_m": (0.100, 0.180),
    "handle_width_m": (0.020, 0.030),
    "handle_thickness_m": (0.012, 0.020),
    "handle_rise_m": (0.0, 0.025),
    "block_length_m": (0.090, 0.160),
    "block_width_m": (0.035, 0.055),
    "block_thickness_m": (0.012, 0.022),
    "bristle_length_m": (0.025, 0.050),
}
CHOICES = {"handle_material": ("wood", "plastic")}
BRISTLE_INSET_M = 0.003  # the bristle pad is this much smaller than the block on each side
REST_MARGIN_M = 0.005  # the COM must lie this far inside the pad's butt-side edge
CANONICAL = {
    # dustpan-set hand brush, beech
    "canonical_0": BrushParams(0.140, 0.025, 0.016, 0.010, 0.130, 0.045, 0.018, 0.035, "wood"),
    # short scrubbing-style brush with a straight plastic handle
    "canonical_1": BrushParams(0.105, 0.028, 0.018, 0.0, 0.100, 0.052, 0.020, 0.028, "plastic"),
    # long soft brush with a swept-up handle
    "canonical_2": BrushParams(0.175, 0.022, 0.014, 0.022, 0.150, 0.040, 0.014, 0.048, "wood"),
}


def build(p: BrushParams, instance: str) -> ObjectModel:
    """Brush from parameters (see module doc for the frame)."""
    Lh, Lb = p.handle_length_m, p.block_length_m
    zb = p.bristle_length_m  # bristles from z = 0 to zb, block above
    zc = zb + p.block_thickness_m / 2
    block = mg.rounded_box((Lb, p.block_width_m, p.block_thickness_m), 0.004, (Lh + Lb / 2, 0, zc))
    inset = BRISTLE_INSET_M
    bristles = mg.rounded_box(
        (Lb - 2 * inset, p.block_width_m - 2 * inset, zb + 0.002), 0.002,
        (Lh + Lb / 2, 0, (zb + 0.002) / 2),
    )  # fmt: skip
    u = np.linspace(0, 1, 16)
    x = u * (Lh + 0.015)  # runs 15 mm into the block
    z = zc + p.handle_rise_m * (1 - np.clip(x / Lh, 0, 1)) ** 2
    path = np.stack([x, np.zeros_like(u), z], 1)
    sec = mg.superellipse(p.handle_width_m / 2, p.handle_thickness_m / 2, 3.0, 24)
    handle = mg.sweep(path, sec, side=(0, 1, 0))
    hh = mg.segment_hulls(mg.sweep_rings(path, sec, side=(0, 1, 0)), 3)
    parts = [
        mg.PartSolid("block", block, "wood"),
        mg.PartSolid("bristles", bristles, "bristle"),
        mg.PartSolid("handle", handle, p.handle_material, hh),
    ]
    keypoints = {"handle_start": path[0], "handle_end": (Lh, 0.0, float(np.interp(Lh, x, z)))}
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


def rests_on_bristles(p: BrushParams) -> bool:
    """Does the brush's centre of mass lie over its bristle pad (``REST_MARGIN_M`` inside)?

    A long solid handle (plastic is 1.7 times as dense as beech) on a short block puts the
    centre of mass behind the pad, and such a brush tips back onto its butt: no real hand
    brush is made so. The range box alone cannot exclude it (seeds 0 and 100045 drew a
    170 mm plastic handle on a 120 mm block), so random draws must pass this test. Masses from
    the solids' nominal volumes (the handle's superellipse section, the block and pad boxes).
    """
    Lh, Lb = p.handle_length_m, p.block_length_m
    rho = mg.MATERIALS
    n = 3.0  # the handle section's exponent in build()
    section = 4 * (p.handle_width_m / 2) * (p.handle_thickness_m / 2)
    section *= math.gamma(1 + 1 / n) ** 2 / math.gamma(1 + 2 / n)
    m_handle = rho[p.handle_material].density_kg_m3 * section * Lh
    m_block = rho["wood"].density_kg_m3 * Lb * p.block_width_m * p.block_thickness_m
    pad = (Lb - 2 * BRISTLE_INSET_M) * (p.block_width_m - 2 * BRISTLE_INSET_M)
    m_pad = rho["bristle"].density_kg_m3 * pad * p.bristle_length_m
    com_x = (m_handle * Lh / 2 + (m_block + m_pad) * (Lh + Lb / 2)) / (m_handle + m_block + m_pad)
    return com_x >= Lh + BRISTLE_INSET_M + REST_MARGIN_M


def make_brush(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """A hand brush: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: handle_start (butt), handle_end (where the handle meets the block).
    Parts: handle, block, bristles.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        BrushParams, class_name=CLASS, instance=instance, seed=seed, canonical=CANONICAL,
        ranges=RANGES, choices=CHOICES, feasible=rests_on_bristles,
    )  # fmt: skip
    return mg.scaled(build(p, name), s)
