"""Realism knobs: the errors of a real rig, applied to rendered (or recorded) views.

The simulated sensor is kinder than a real one: its cameras are perfectly calibrated, its masks
are exact and its depth has neither holes nor flying pixels. The paper's failure cases come
from exactly these. :func:`apply_realism` adds them to the views an observation source
returned, engine-agnostically (the pipeline calls it right after the source, before fusion), with
its own seeded generator so that turning a knob on does not change the rest of the trial's
random stream. Every knob is off (0) by default; docs/config.md lists them and
``benchmarks/bench_realism.py`` measures stability and task suitability against each level.

What each knob does, per view:

* ``extrinsic_translation_mm`` / ``extrinsic_rotation_deg``: the pose the planner is told,
  ``T_world_cam``, is the true one times a camera-frame error of exactly this translation (in a
  random direction) and rotation (about a random axis through the camera centre): a
  calibration error. The pixels stay those of the true pose.
* ``mask_erosion_px`` / ``mask_dilation_px``: the mask loses (gains) a band this wide at its
  border (an elliptical structuring element), as a segmenter that bleeds onto the tray.
* ``spurious_blobs``: this many discs of ``spurious_blob_radius_px`` pixels, centred on pixels
  with depth outside the object, are added to the mask (a segmenter's false positives).
* ``depth_hole_fraction``: discs of ``depth_hole_radius_px`` centred on object pixels lose their
  depth until about this fraction of the object's pixels has none (stereo matching failures).
* ``flying_pixel_fraction``: this fraction of the pixels at a depth edge (a jump over
  ``flying_edge_jump_m`` to a neighbour) takes a depth drawn uniformly between the near and the
  far side of the edge (mixed pixels of a stereo or ToF camera); their variance is unchanged,
  as the sensor does not know.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import make_pose, rotation_about
from taskgrasp_core.types import CameraSpec, RGBDView
from taskgrasp_core.validation import Range, check_fields

Float = NDArray[np.float64]

# Second word of the realism generator's seed, so its stream is its own (see apply_realism).
REALISM_STREAM = 0x5EA1


@dataclass(frozen=True)
class RealismSettings:
    """Seeded errors of a real rig (module docstring); all 0 = the views as the source gave."""

    extrinsic_translation_mm: Annotated[float, Range(0.0, 100.0)] = 0.0
    extrinsic_rotation_deg: Annotated[float, Range(0.0, 30.0)] = 0.0
    mask_erosion_px: Annotated[int, Range(0, 64)] = 0
    mask_dilation_px: Annotated[int, Range(0, 64)] = 0
    spurious_blobs: Annotated[int, Range(0, 1000)] = 0
    spurious_blob_radius_px: Annotated[int, Range(1, 256)] = 8
    depth_hole_fraction: Annotated[float, Range(0.0, 1.0)] = 0.0
    depth_hole_radius_px: Annotated[int, Range(1, 256)] = 4
    flying_pixel_fraction: Annotated[float, Range(0.0, 1.0)] = 0.0
    flying_edge_jump_m: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.01

    def __post_init__(self) -> None:
        check_fields(self, "realism")

    @property
    def active(self) -> bool:
        """True when any knob is on."""
        return any(
            getattr(self, k) > 0
            for k in (
                "extrinsic_translation_mm",
                "extrinsic_rotation_deg",
                "mask_erosion_px",
                "mask_dilation_px",
                "spurious_blobs",
                "depth_hole_fraction",
                "flying_pixel_fraction",
            )
        )


def realism_rng(trial_seed: int) -> np.random.Generator:
    """The realism knobs' own generator for a trial seed."""
    return np.random.default_rng((int(trial_seed), REALISM_STREAM))


def _unit(rng: np.random.Generator) -> Float:
    v = rng.standard_normal(3)
    return v / max(float(np.linalg.norm(v)), 1e-12)


def miscalibrated(camera: CameraSpec, s: RealismSettings, rng: np.random.Generator) -> CameraSpec:
    """The camera with the calibration error applied to the pose the planner is told."""
    R = rotation_about(_unit(rng), math.radians(s.extrinsic_rotation_deg))
    t = _unit(rng) * s.extrinsic_translation_mm * 1e-3
    # The error sits in the camera frame: about the camera centre, along a random direction.
    return replace(camera, T_world_cam=camera.T_world_cam @ make_pose(R, t))


def _disc(radius_px: int) -> NDArray[np.uint8]:
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))
    return np.asarray(k, dtype=np.uint8)


def _stamp(shape: tuple[int, int], centres: NDArray[np.int64], radius_px: int) -> NDArray[np.bool_]:
    """A boolean image with a disc of ``radius_px`` at each (row, col) centre."""
    import cv2

    seeds = np.zeros(shape, np.uint8)
    if len(centres):
        seeds[centres[:, 0], centres[:, 1]] = 1
    return cv2.dilate(seeds, _disc(radius_px)) > 0


def with_depth_holes(
    depth_m: Float, mask: NDArray[np.bool_], s: RealismSettings, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Pixels that lose their depth: discs on object pixels covering about the asked fraction."""
    obj = np.argwhere(mask & (depth_m > 0))
    if s.depth_hole_fraction <= 0 or len(obj) == 0:
        return np.zeros(depth_m.shape, bool)
    disc_area = math.pi * s.depth_hole_radius_px**2
    n = max(1, round(s.depth_hole_fraction * len(obj) / disc_area))
    n = min(n, len(obj))
    centres = obj[rng.choice(len(obj), size=n, replace=False)]
    return _stamp(depth_m.shape, centres, s.depth_hole_radius_px)


def with_flying_pixels(depth_m: Float, s: RealismSettings, rng: np.random.Generator) -> Float:
    """Depth with a fraction of edge pixels moved between the near and far side of the edge."""
    import cv2

    if s.flying_pixel_fraction <= 0:
        return depth_m
    valid = depth_m > 0
    k = np.ones((3, 3), np.uint8)
    near = cv2.erode(np.where(valid, depth_m, np.inf).astype(np.float32), k).astype(np.float64)
    far = cv2.dilate(depth_m.astype(np.float32), k).astype(np.float64)
    edge = valid & np.isfinite(near) & (far - near > s.flying_edge_jump_m)
    idx = np.argwhere(edge)
    if len(idx) == 0:
        return depth_m
    pick = idx[rng.random(len(idx)) < s.flying_pixel_fraction]
    out = depth_m.copy()
    r, c = pick[:, 0], pick[:, 1]
    out[r, c] = near[r, c] + rng.random(len(pick)) * (far[r, c] - near[r, c])
    return out


def degrade_mask(
    mask: NDArray[np.bool_], depth_m: Float, s: RealismSettings, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """The mask after erosion, dilation and spurious blobs (in this order)."""
    import cv2

    m = mask.astype(np.uint8)
    if s.mask_erosion_px:
        m = np.asarray(cv2.erode(m, _disc(int(s.mask_erosion_px))), dtype=np.uint8)
    if s.mask_dilation_px:
        m = np.asarray(cv2.dilate(m, _disc(int(s.mask_dilation_px))), dtype=np.uint8)
    out = m > 0
    if s.spurious_blobs:
        bg = np.argwhere(~out & (depth_m > 0))
        if len(bg):
            n = min(int(s.spurious_blobs), len(bg))
            centres = bg[rng.choice(len(bg), size=n, replace=False)]
            out |= _stamp(mask.shape, centres, s.spurious_blob_radius_px)
    return out


def apply_realism(
    views: Sequence[RGBDView], s: RealismSettings, rng: np.random.Generator
) -> tuple[RGBDView, ...]:
    """The views with every active knob applied; the same views when none is.

    Returns a new tuple; the order of random draws is fixed per view (holes, flying pixels,
    mask, calibration), so one knob's level does not reshuffle another's draws.
    """
    if not s.active:
        return tuple(views)
    out = []
    for view in views:
        depth = view.depth_m
        var = view.depth_var_m2
        hole_rng, fly_rng, mask_rng, cal_rng = (
            np.random.default_rng(x) for x in rng.integers(0, 2**63 - 1, size=4)
        )
        holes = with_depth_holes(depth, view.mask, s, hole_rng)
        depth = np.where(holes, 0.0, depth)
        depth = with_flying_pixels(depth, s, fly_rng)
        var = np.where(depth > 0, var, 0.0)
        mask = degrade_mask(view.mask, depth, s, mask_rng)
        camera = view.camera
        if s.extrinsic_translation_mm > 0 or s.extrinsic_rotation_deg > 0:
            camera = miscalibrated(camera, s, cal_rng)
        out.append(RGBDView(camera, view.rgb, depth, mask, var))
    return tuple(out)
