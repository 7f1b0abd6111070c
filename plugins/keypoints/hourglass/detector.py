"""The hourglass :class:`~taskgrasp_core.protocols.KeypointDetector`: per-view heatmaps on the
object crop, sub-pixel peaks, then multi-view triangulation (:mod:`.triangulate`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError
from taskgrasp_core.types import Keypoints3D, KeypointSchema, RGBDView
from taskgrasp_core.validation import Range, checked
from taskgrasp_plugins.keypoints.hourglass import weights as wfile
from taskgrasp_plugins.keypoints.hourglass.crop import Crop, cut, network_input, object_crop
from taskgrasp_plugins.keypoints.hourglass.triangulate import (
    object_surface_points,
    projection_matrix,
    triangulate,
)


@dataclass(frozen=True)
class ViewDetection:
    """The 2D detections of one view.

    Attributes:
        view: camera name.
        crop: the crop the network saw.
        heatmaps: (K, R, R) float32, the last stack's heatmaps of the class's channels.
        uv_px: (K, 2) float64 sub-pixel peaks, image pixels.
        confidence: (K,) float64 peak heights clipped to [0, 1].
    """

    view: str
    crop: Crop
    heatmaps: NDArray[np.float32]
    uv_px: NDArray[np.float64]
    confidence: NDArray[np.float64]


class HourglassDetector:
    """Stacked-hourglass keypoints, triangulated over the views.

    Every keyword is a key of ``conf/keypoints/hourglass.yaml`` (see docs/keypoints.md).

    Args:
        weights: model file; empty for the packaged one.
        device: ``"cpu"``, ``"cuda"`` or ``"auto"`` (CUDA when present).
        threads: torch CPU threads (0: leave torch's default).
        peak_radius: half-size of the soft-argmax window, heatmap pixels.
        min_confidence: a view's detection counts for triangulation from this peak height on.
        min_views: views that must agree for a keypoint to be reported.
        reprojection_gate_px: inlier gate of the RANSAC over view pairs, image pixels.
        depth_check_m: a triangulated keypoint farther than this from the object's depth points
            is reported missing.
    """

    @checked("keypoints")
    def __init__(
        self,
        *,
        weights: str = "",
        device: Literal["cpu", "cuda", "auto"] = "cpu",
        threads: Annotated[int, Range(0, 256)] = 1,
        peak_radius: Annotated[int, Range(0, 64)] = 2,
        min_confidence: Annotated[float, Range(0.0, 1.0)] = 0.05,
        # Triangulation needs two views.
        min_views: Annotated[int, Range(2, 64)] = 2,
        reprojection_gate_px: Annotated[float, Range(0.0, 1000.0, low_open=True)] = 8.0,
        depth_check_m: Annotated[float, Range(0.0, 1.0, low_open=True)] = 0.04,
    ) -> None:
        import torch

        from taskgrasp_plugins.keypoints.hourglass.network import StackedHourglass

        if threads > 0:
            torch.set_num_threads(int(threads))
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        self.model_file = wfile.load(Path(weights) if weights else None)
        self._torch = torch
        self._device = torch.device(device)
        net = StackedHourglass(**self.model_file.network)
        try:
            net.load_state_dict(self.model_file.state_dict)
        except RuntimeError as err:
            raise InputError(
                f"keypoints.weights: model file {self.model_file.path} does not fit its own "
                f"network settings: {err}"
            ) from err
        self._net = net.to(self._device).eval()
        self._input_px = int(self.model_file.network["input_px"])
        self._heatmap_px = int(self.model_file.network["heatmap_px"])
        self._pad_frac = float(self.model_file.crop["pad_frac"])
        self.peak_radius = int(peak_radius)
        self.min_confidence = float(min_confidence)
        self.min_views = int(min_views)
        self.gate_px = float(reprojection_gate_px)
        self.depth_check_m = float(depth_check_m)

    def detect_2d(
        self, views: Sequence[RGBDView], schema: KeypointSchema
    ) -> tuple[ViewDetection, ...]:
        """Heatmaps and sub-pixel peaks of ``schema``'s keypoints in every view (one batch)."""
        from taskgrasp_plugins.keypoints.hourglass.network import soft_argmax_peaks

        torch = self._torch
        channels = self.model_file.channels(schema)
        crops = [object_crop(v, self._input_px, self._pad_frac) for v in views]
        x = np.stack([network_input(*cut(v, c)) for v, c in zip(views, crops, strict=True)])
        with torch.no_grad():
            hm = self._net(torch.from_numpy(x).to(self._device))[-1][:, channels].float().cpu()
        xy, conf = soft_argmax_peaks(hm, self.peak_radius)
        r = self._input_px / self._heatmap_px
        out = []
        for i, (v, c) in enumerate(zip(views, crops, strict=True)):
            uv_crop = (xy[i].numpy().astype(np.float64) + 0.5) * r - 0.5
            out.append(
                ViewDetection(
                    v.camera.name,
                    c,
                    hm[i].numpy(),
                    c.to_image(uv_crop),
                    conf[i].numpy().astype(np.float64),
                )
            )
        return tuple(out)

    def detect(self, views: Sequence[RGBDView], schema: KeypointSchema) -> Keypoints3D:
        """The 3D skeleton: keypoints found in >= ``min_views`` agreeing views, the rest listed
        in ``missing`` with the reason."""
        det = self.detect_2d(views, schema)
        P = [projection_matrix(v.camera) for v in views]
        surface = object_surface_points(views)
        tree = None
        if len(surface):
            from scipy.spatial import cKDTree

            tree = cKDTree(surface)
        found: dict[str, NDArray[np.float64]] = {}
        conf: dict[str, float] = {}
        missing: dict[str, str] = {}
        for k, name in enumerate(schema.names):
            uv = np.stack([d.uv_px[k] for d in det])
            w = np.array([d.confidence[k] for d in det])
            t = triangulate(
                P,
                uv,
                w,
                min_confidence=self.min_confidence,
                min_views=self.min_views,
                gate_px=self.gate_px,
            )
            if t.point_world is None:
                missing[name] = t.reason
                continue
            if tree is not None:
                gap = float(tree.query(t.point_world)[0])
                if gap > self.depth_check_m:
                    missing[name] = (
                        f"triangulated {1000 * gap:.0f} mm from the object's depth points "
                        f"(limit {1000 * self.depth_check_m:.0f} mm)"
                    )
                    continue
            found[name] = t.point_world
            conf[name] = t.confidence
        return Keypoints3D.from_schema(schema, found, conf, missing)
