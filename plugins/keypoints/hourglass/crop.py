"""The square crop around the segmented object that the network sees, and its inverse.

A crop is the mask's bounding box, made square about its centre and grown by ``pad_frac`` on
every side, resampled to ``out_px`` x ``out_px``. Pixel convention: integer coordinates are pixel
centres, so image pixel ``u`` maps to crop pixel ``(u + 0.5 - x0) * out_px / side - 0.5``. Parts
of the crop outside the image are filled with 0 (black, no mask, no depth).

The network input (:func:`network_input`) is 5 channels: RGB in [0, 1], the object mask, and the
depth relative to the object's median depth divided by ``depth_scale_m`` and clipped to
[-1, 1] (0 where the sensor returned nothing), so the network sees shape, not distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError
from taskgrasp_core.types import RGBDView

DEPTH_SCALE_M = 0.1


@dataclass(frozen=True)
class Crop:
    """A square image window: top-left corner ``(x0, y0)`` and side, image pixels (float)."""

    x0_px: float
    y0_px: float
    side_px: float
    out_px: int

    @property
    def A_crop_img(self) -> NDArray[np.float64]:
        """2x3 affine map from image pixels to crop pixels (pixel-centre convention)."""
        s = self.out_px / self.side_px
        return np.array(
            [[s, 0.0, (0.5 - self.x0_px) * s - 0.5], [0.0, s, (0.5 - self.y0_px) * s - 0.5]]
        )

    def to_image(self, uv_crop: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., 2) crop pixels -> image pixels."""
        s = self.side_px / self.out_px
        return (np.asarray(uv_crop, dtype=np.float64) + 0.5) * s + [self.x0_px, self.y0_px] - 0.5

    def to_crop(self, uv_img: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., 2) image pixels -> crop pixels."""
        s = self.out_px / self.side_px
        return (np.asarray(uv_img, dtype=np.float64) + 0.5 - [self.x0_px, self.y0_px]) * s - 0.5


def object_crop(view: RGBDView, out_px: int, pad_frac: float) -> Crop:
    """The crop of the object's mask in ``view``.

    Raises :class:`InputError` naming the view when the mask is empty or the box lies entirely
    outside the image.
    """
    ys, xs = np.nonzero(view.mask)
    if len(xs) == 0:
        raise InputError(
            f"keypoints: view {view.camera.name!r} has an empty object mask; cannot crop"
        )
    x_lo, x_hi = float(xs.min()), float(xs.max()) + 1.0
    y_lo, y_hi = float(ys.min()), float(ys.max()) + 1.0
    side = max(x_hi - x_lo, y_hi - y_lo) * (1.0 + 2.0 * pad_frac)
    cx, cy = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
    crop = Crop(cx - side / 2, cy - side / 2, side, out_px)
    h, w = view.mask.shape
    if crop.x0_px >= w or crop.y0_px >= h or crop.x0_px + side <= 0 or crop.y0_px + side <= 0:
        raise InputError(f"keypoints: view {view.camera.name!r}: the crop lies outside the image")
    return crop


def cut(
    view: RGBDView, crop: Crop
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.float32]]:
    """Resample ``view`` into ``crop``: rgb (S, S, 3) uint8, mask (S, S) uint8, depth (S, S)
    float32 metres (0 = no return)."""
    A, size = crop.A_crop_img, (crop.out_px, crop.out_px)
    rgb = cv2.warpAffine(view.rgb, A, size, flags=cv2.INTER_AREA, borderValue=0)
    mask = cv2.warpAffine(
        view.mask.astype(np.uint8), A, size, flags=cv2.INTER_NEAREST, borderValue=0
    )
    depth = cv2.warpAffine(
        view.depth_m.astype(np.float32), A, size, flags=cv2.INTER_NEAREST, borderValue=0
    )
    return rgb, mask, depth


def network_input(
    rgb: NDArray[np.uint8], mask: NDArray[np.uint8], depth_m: NDArray[np.floating]
) -> NDArray[np.float32]:
    """The 5-channel network input (5, S, S) float32 from a crop's rgb, mask and depth."""
    d = np.asarray(depth_m, dtype=np.float32)
    m = np.asarray(mask) > 0
    ok = m & (d > 0)
    ref = float(np.median(d[ok])) if ok.any() else 0.0
    rel = np.where(d > 0, np.clip((d - ref) / DEPTH_SCALE_M, -1.0, 1.0), 0.0)
    out = np.empty((5, *d.shape), dtype=np.float32)
    out[:3] = np.moveaxis(np.asarray(rgb, dtype=np.float32) / 255.0, -1, 0)
    out[3] = m
    out[4] = rel
    return out
