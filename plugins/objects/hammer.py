"""Hammer generator: an oval handle through a heavy steel head with a face and a claw or peen.

Build frame: the handle axis is +x from the butt (x = 0) to the top of the head; the head runs
along y (striking face toward +y, claw or peen toward -y); the hammer lies on its side (z is
the thin direction). Ranges follow 8-20 oz claw and ball-peen hammers (overall 250-360 mm,
faces 22-32 mm; a 16 oz claw hammer is about 330 mm long with a 450-500 g head).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg
from taskgrasp_plugins.objects.params import check_scale, resolve_instance

CLASS = "hammer"
PART_NAMES = ("handle", "head", "face", "claw", "peen")
PART_RGBA = {
    "handle": (0.80, 0.60, 0.35, 1.0),
    "head": (0.45, 0.47, 0.52, 1.0),
    "face": (0.85, 0.20, 0.20, 1.0),
    "claw": (0.25, 0.35, 0.80, 1.0),
    "peen": (0.60, 0.30, 0.75, 1.0),
}
# handle_start / handle_end as for the screwdriver (so its tool-use model transfers); the
# third keypoint, the centre of the striking face, is off the handle axis and fixes the
# plane of the head.
KEYPOINT_NAMES = ("handle_start", "handle_end", "face")
KEYPOINT_LINKS = ((0, 1), (1, 2))


@dataclass(frozen=True)
class HammerParams:
    """Dimensions of one hammer (metres)."""

    handle_length_m: float  # butt to top of the head
    handle_width_m: float  # oval section, in the plane of the head
    handle_thickness_m: float
    grip_flare: float  # butt width / handle width
    head_height_m: float  # head extent along the handle
    face_diameter_m: float
    face_length_m: float  # handle axis to striking face
    back_length_m: float  # handle axis to the claw tip or the peen's end
    head_shape: str
    handle_material: str


RANGES = {
    "handle_length_m": (0.250, 0.360),
    "handle_width_m": (0.028, 0.036),
    "handle_thickness_m": (0.019, 0.026),
    "grip_flare": (1.0, 1.25),
    "head_height_m": (0.024, 0.034),
    "face_diameter_m": (0.022, 0.032),
    "face_length_m": (0.035, 0.055),
    "back_length_m": (0.045, 0.075),
}
CHOICES = {"head_shape": ("claw", "ball_peen"), "handle_material": ("wood", "rubber")}
CANONICAL = {
    # 16 oz curved claw hammer, hickory handle
    "canonical_0": HammerParams(
        0.330, 0.032, 0.023, 1.15, 0.030, 0.029, 0.050, 0.070, "claw", "wood"
    ),  # fmt: skip
    # 12 oz ball-peen hammer
    "canonical_1": HammerParams(
        0.300, 0.030, 0.022, 1.10, 0.028, 0.026, 0.045, 0.050, "ball_peen", "wood"
    ),  # fmt: skip
    # short 8 oz claw hammer with a rubber grip
    "canonical_2": HammerParams(
        0.260, 0.029, 0.021, 1.20, 0.025, 0.023, 0.038, 0.055, "claw", "rubber"
    ),  # fmt: skip
}


def build(p: HammerParams, instance: str) -> ObjectModel:
    """Hammer from parameters (see module doc for the frame)."""
    L, hh = p.handle_length_m, p.head_height_m
    xh = L - hh / 2  # head centre on the handle axis
    u = np.linspace(0, 1, 20)
    # grip swell at the butt, slim neck below the head
    scale_w = p.grip_flare - (p.grip_flare - 0.85) * np.clip(u / 0.85, 0, 1) ** 1.2
    scale_w = np.where(u > 0.85, 0.85, scale_w)
    sections = [
        mg.superellipse(0.5 * p.handle_width_m * s, 0.5 * p.handle_thickness_m * min(s, 1.0), 2.5)
        for s in scale_w
    ]
    path = np.stack([u * (L - 0.002), np.zeros_like(u), np.zeros_like(u)], 1)
    handle = mg.sweep(path, sections, side=(0, 1, 0))
    handle_hulls = mg.segment_hulls(mg.sweep_rings(path, sections, side=(0, 1, 0)), 3)

    thick = 0.85 * p.face_diameter_m  # head thickness (z)
    eye_half = 0.65 * p.handle_width_m
    eye = mg.rounded_box((hh, 2 * eye_half, thick), 0.003, (xh, 0, 0))
    rf = p.face_diameter_m / 2
    face_depth = 0.004

    def ycyl(y0: float, y1: float, r0: float, r1: float) -> tuple:
        ys = np.array([y0, y1])
        pth = np.stack([np.full(2, xh), ys, np.zeros(2)], 1)
        secs = [mg.circle(r0, 32), mg.circle(r1, 32)]
        return mg.sweep(pth, secs, side=(0, 0, 1)), mg.sweep_rings(pth, secs, side=(0, 0, 1))

    neck, neck_r = ycyl(eye_half - 0.003, p.face_length_m - face_depth, 0.8 * rf, rf)
    face, face_r = ycyl(p.face_length_m - face_depth, p.face_length_m, rf, 0.88 * rf)
    parts = [
        mg.PartSolid("head", eye, "steel"),
        mg.PartSolid("head", neck, "steel", [neck_r.reshape(-1, 3)]),
        mg.PartSolid("face", face, "steel", [face_r.reshape(-1, 3)]),
    ]
    back = p.back_length_m
    if p.head_shape == "claw":
        # two prongs curving back toward the handle, split by a widening V notch
        s = np.linspace(0, 1, 12)
        y = -(eye_half - 0.004) - (back - eye_half + 0.004) * s
        x = xh - 0.35 * hh * s**2 - 0.1 * hh * s
        cpath = np.stack([x, y, np.zeros_like(s)], 1)
        prong = 0.5 * thick
        for sign in (-1, 1):
            gap = 0.0045 * s
            zc = sign * (0.5 * gap + 0.5 * prong * (1 - 0.3 * s))
            pp = cpath + np.stack([np.zeros_like(s), np.zeros_like(s), zc], 1)
            secs = [
                np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
                * np.array([prong * (1 - 0.3 * si), 0.9 * hh * (1 - 0.85 * si) + 0.002])
                for si in s
            ]
            solid = mg.sweep(pp, secs, side=(0, 0, 1))
            rings = mg.sweep_rings(pp, secs, side=(0, 0, 1))
            parts.append(mg.PartSolid("claw", solid, "steel", mg.segment_hulls(rings, 4)))
    else:
        rb = 0.45 * p.face_diameter_m
        pneck, pneck_r = ycyl(-(eye_half - 0.003), -(back - rb), 0.75 * rf, 0.6 * rb)
        ball = mg.m3d.Manifold.sphere(rb, 32).translate([xh, -(back - rb), 0])
        parts.append(mg.PartSolid("head", pneck, "steel", [pneck_r.reshape(-1, 3)]))
        parts.append(mg.PartSolid("peen", ball, "steel"))
    parts.append(mg.PartSolid("handle", handle, p.handle_material, handle_hulls))
    keypoints = {
        "handle_start": (0.0, 0.0, 0.0),
        "handle_end": (L - hh, 0.0, 0.0),
        "face": (xh, p.face_length_m, 0.0),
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


def make_hammer(*, instance: str = "canonical_0", seed: int = 0, scale: float = 1.0) -> ObjectModel:
    """A hammer: ``instance`` is one of ``CANONICAL`` or ``"random"`` (uses ``seed``).

    Keypoints: handle_start (butt), handle_end (where the handle enters the head), face
    (centre of the striking face). Parts: handle, head, face, claw, peen.
    """
    s = check_scale(scale, CLASS)
    p, name = resolve_instance(
        HammerParams, class_name=CLASS, instance=instance, seed=seed, canonical=CANONICAL,
        ranges=RANGES, choices=CHOICES,
    )  # fmt: skip
    return mg.scaled(build(p, name), s)
