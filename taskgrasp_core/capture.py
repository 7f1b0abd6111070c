"""Recorded captures: a folder of RGB-D frames and one ``capture.json`` (docs/capture.md).

A capture is what a robot with a depth camera records: per frame a colour PNG (8-bit RGB), a
16-bit depth PNG (``depth_scale_m`` metres per unit, 0 = no return), optionally a mask PNG
(non-zero on the object) and a 16-bit depth-std PNG; and in ``capture.json`` the intrinsics and
``T_world_cam`` of every frame, the support plane height, the object's class and, where known,
the robot base pose and ground-truth keypoints. :func:`load_capture` validates all of it and
fails with a :class:`~taskgrasp_core.errors.CaptureError` naming the file and the field;
:func:`write_capture` writes views in exactly this format (``output.capture=true``).

The world frame of a capture must have z normal to the support plane, pointing up (the
planner keeps the hand above ``support_z_m``). A real rig's base frame usually qualifies.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import CaptureError, InputError
from taskgrasp_core.sensor import DepthNoiseModel, depth_variance_of_image
from taskgrasp_core.types import (
    CameraIntrinsics,
    CameraSpec,
    Keypoints3D,
    RGBDView,
)

CAPTURE_FORMAT = "taskgrasp-capture"
CAPTURE_VERSION = 1
CAPTURE_FILE = "capture.json"
DEFAULT_DEPTH_SCALE_M = 1e-4  # 0.1 mm per unit: 6.5 m range, finer than the D415's noise
DEFAULT_STD_SCALE_M = 1e-6  # 1 um per unit of the depth-std PNG: up to 65 mm
_UINT16_MAX = 65535

Float = NDArray[np.float64]


@dataclass(frozen=True)
class DepthFaults:
    """Pixels of one frame whose raw depth was not a usable distance, set to 0 (no return).

    ``zero`` counts the sensor's own "no return" pixels; the others are faults a driver or a
    conversion produced. All are ignored by fusion.
    """

    nan: int = 0
    inf: int = 0
    negative: int = 0
    zero: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counts by kind."""
        return {"nan": self.nan, "inf": self.inf, "negative": self.negative, "zero": self.zero}


def clean_depth(depth_m: Any) -> tuple[Float, DepthFaults]:
    """Depth with NaN, inf and negative values set to 0, and how many of each there were.

    >>> d, f = clean_depth(np.array([[0.5, np.nan], [-1.0, 0.0]]))
    >>> d.tolist(), f.as_dict()
    ([[0.5, 0.0], [0.0, 0.0]], {'nan': 1, 'inf': 0, 'negative': 1, 'zero': 1})
    """
    d = np.asarray(depth_m, dtype=np.float64)
    nan = np.isnan(d)
    inf = np.isinf(d)
    neg = ~nan & ~inf & (d < 0)
    zero = d == 0
    faults = DepthFaults(int(nan.sum()), int(inf.sum()), int(neg.sum()), int(zero.sum()))
    return np.where(nan | inf | neg, 0.0, d), faults


@dataclass(frozen=True)
class Capture:
    """A loaded capture.

    Attributes:
        path: the folder.
        object_class: the object's class (a registered object name, e.g. ``screwdriver``).
        support_z_m: world z of the plane the object rests on.
        views: one view per frame; masks are all False where the capture has none
            (``has_masks`` says which frames had one).
        has_masks: per frame, whether the capture gave a mask.
        depth_faults: frame name -> the depth faults found and zeroed.
        T_world_base: the robot base pose, when the capture gives it.
        keypoints_truth: ground-truth keypoints, when the capture gives them (a simulated one).
        depth_std_given: per frame, whether the depth std came from the capture (else from the
            sensor model ``sensor``).
        sensor: the depth noise model used for frames without a depth-std PNG.
    """

    path: Path
    object_class: str
    support_z_m: float
    views: tuple[RGBDView, ...]
    has_masks: tuple[bool, ...]
    depth_faults: Mapping[str, DepthFaults] = field(default_factory=dict)
    T_world_base: Float | None = None
    keypoints_truth: Keypoints3D | None = None
    depth_std_given: tuple[bool, ...] = ()
    sensor: DepthNoiseModel = field(default_factory=DepthNoiseModel)


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


class _Fields:
    """Typed access to a JSON mapping that names the file and the field in every error."""

    def __init__(self, data: Any, file: Path, prefix: str = "") -> None:
        if not isinstance(data, Mapping):
            raise CaptureError(
                f"{file}: {prefix.rstrip('.') or 'top level'}: expected an object, got "
                f"{type(data).__name__}"
            )
        self.data, self.file, self.prefix = data, file, prefix

    def err(self, key: str, what: str) -> CaptureError:
        return CaptureError(f"{self.file}: field {self.prefix}{key}: {what}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def get(self, key: str) -> Any:
        if key not in self.data:
            raise self.err(key, "missing")
        return self.data[key]

    def number(self, key: str, default: float | None = None, positive: bool = False) -> float:
        if default is not None and not self.has(key):
            return default
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(key, f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.err(key, f"expected a positive number, got {v!r}")
        return float(v)

    def integer(self, key: str) -> int:
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise self.err(key, f"expected a positive integer, got {v!r}")
        return v

    def string(self, key: str) -> str:
        v = self.get(key)
        if not isinstance(v, str) or not v:
            raise self.err(key, f"expected a non-empty string, got {v!r}")
        return v

    def pose(self, key: str) -> Float:
        v = self.get(key)
        try:
            T = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.err(key, f"expected a 4x4 matrix of numbers, got {v!r}") from None
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise self.err(key, f"expected a 4x4 matrix of finite numbers, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(T[3], (0, 0, 0, 1), atol=1e-6) or not np.allclose(
            R @ R.T, np.eye(3), atol=1e-4
        ):
            raise self.err(
                key, "expected a rigid transform (orthonormal rotation, last row 0 0 0 1)"
            )
        if np.linalg.det(R) < 0:
            raise self.err(key, "rotation has determinant -1 (a reflection)")
        return T

    def sub(self, key: str) -> _Fields:
        return _Fields(self.get(key), self.file, f"{self.prefix}{key}.")


def _read_png(path: Path, what: str, field_name: str) -> NDArray[Any]:
    import cv2

    if not path.is_file():
        raise CaptureError(f"{path}: missing ({what}, named by field {field_name})")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise CaptureError(f"{path}: not a readable PNG ({what}, field {field_name})")
    return np.asarray(img)


def _intrinsics(f: _Fields) -> CameraIntrinsics:
    try:
        return CameraIntrinsics(
            f.integer("width_px"),
            f.integer("height_px"),
            f.number("fx_px", positive=True),
            f.number("fy_px", positive=True),
            f.number("cx_px"),
            f.number("cy_px"),
        )
    except InputError as exc:
        raise CaptureError(f"{f.file}: field {f.prefix.rstrip('.')}: {exc}") from None


def _check_size(
    img: NDArray[Any], intr: CameraIntrinsics, path: Path, frame: str, what: str
) -> None:
    h, w = img.shape[:2]
    if (w, h) != (intr.width_px, intr.height_px):
        raise CaptureError(
            f"{path}: {what} of frame {frame!r} is {w}x{h} px, but its intrinsics say "
            f"{intr.width_px}x{intr.height_px} (width_px x height_px)"
        )


def _read_u16(
    root: Path, f: _Fields, key: str, what: str, frame: str, intr: CameraIntrinsics
) -> NDArray[Any]:
    """The 16-bit single-channel PNG named by field ``key`` of a frame, checked against the
    frame's intrinsics (depth and depth std)."""
    path = root / f.string(key)
    raw = _read_png(path, f"{what} of frame {frame!r}", f"{f.prefix}{key}")
    if raw.ndim != 2 or raw.dtype != np.uint16:
        raise CaptureError(
            f"{path}: {what} of frame {frame!r} must be a 16-bit single-channel PNG, got dtype "
            f"{raw.dtype} shape {raw.shape}"
        )
    _check_size(raw, intr, path, frame, what)
    return raw


def load_capture(path: str | os.PathLike[str]) -> Capture:
    """Read and validate the capture folder at ``path`` (docs/capture.md).

    Raises :class:`CaptureError` naming the file and the field of anything missing or malformed.
    """
    import cv2

    root = Path(path).expanduser()
    if not root.is_dir():
        raise CaptureError(f"{root}: capture folder not found (source.path)")
    file = root / CAPTURE_FILE
    if not file.is_file():
        raise CaptureError(f"{file}: missing (every capture folder has one; docs/capture.md)")
    try:
        data = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CaptureError(f"{file}: not valid JSON: {exc}") from None
    top = _Fields(data, file)
    fmt = top.get("format")
    if fmt != CAPTURE_FORMAT:
        raise top.err("format", f"expected {CAPTURE_FORMAT!r}, got {fmt!r}")
    version = top.get("version")
    if version != CAPTURE_VERSION:
        raise top.err("version", f"expected {CAPTURE_VERSION}, got {version!r}")
    object_class = top.string("object_class")
    support_z_m = top.sub("support_plane").number("z_m")
    depth_scale = top.number("depth_scale_m", positive=True)
    std_scale = top.number("depth_std_scale_m", DEFAULT_STD_SCALE_M, positive=True)
    sensor = DepthNoiseModel()
    if top.has("sensor"):
        s = top.sub("sensor")
        valid = set(DepthNoiseModel.__dataclass_fields__)
        for key in s.data:
            if key not in valid:
                raise s.err(key, f"unknown key; valid keys: {sorted(valid)}")
        try:
            sensor = DepthNoiseModel(**dict(s.data))
        except (TypeError, ValueError) as exc:
            raise CaptureError(f"{file}: field sensor: {exc}") from None
    T_world_base = top.pose("T_world_base") if top.has("T_world_base") else None
    shared = _intrinsics(top.sub("intrinsics")) if top.has("intrinsics") else None
    frames = top.get("frames")
    if not isinstance(frames, list) or not frames:
        raise top.err("frames", f"expected a non-empty list of frames, got {frames!r}")
    views, has_masks, faults, std_given, names = [], [], {}, [], set()
    for i, raw in enumerate(frames):
        f = _Fields(raw, file, f"frames[{i}].")
        name = f.string("name")
        if name in names:
            raise f.err("name", f"frame name {name!r} used twice")
        names.add(name)
        if f.has("intrinsics"):
            intr = _intrinsics(f.sub("intrinsics"))
        elif shared is not None:
            intr = shared
        else:
            raise f.err("intrinsics", "missing (and no top-level intrinsics)")
        T_world_cam = f.pose("T_world_cam")
        color_path = root / f.string("color")
        color = _read_png(color_path, f"colour of frame {name!r}", f"{f.prefix}color")
        if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
            raise CaptureError(
                f"{color_path}: colour of frame {name!r} must be 8-bit RGB, got dtype "
                f"{color.dtype} shape {color.shape}"
            )
        _check_size(color, intr, color_path, name, "colour")
        depth_raw = _read_u16(root, f, "depth", "depth", name, intr)
        depth, fault = clean_depth(depth_raw.astype(np.float64) * depth_scale)
        faults[name] = fault
        if f.has("mask"):
            mask_path = root / f.string("mask")
            m = _read_png(mask_path, f"mask of frame {name!r}", f"{f.prefix}mask")
            if m.ndim == 3:
                m = m.max(axis=2)
            _check_size(m, intr, mask_path, name, "mask")
            mask = np.asarray(m) > 0
            has_masks.append(True)
        else:
            mask = np.zeros(depth.shape, bool)
            has_masks.append(False)
        if f.has("depth_std"):
            s_raw = _read_u16(root, f, "depth_std", "depth std", name, intr)
            var = (s_raw.astype(np.float64) * std_scale) ** 2
            std_given.append(True)
        else:
            var = depth_variance_of_image(  # eqs. 7-9 on the measured depth
                depth, intr.fx_px, intr.fy_px, intr.cx_px, intr.cy_px, sensor
            )
            std_given.append(False)
        var = np.where(depth > 0, var, 0.0)
        rgb = np.ascontiguousarray(cv2.cvtColor(color, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        views.append(RGBDView(CameraSpec(name, intr, T_world_cam), rgb, depth, mask, var))
    truth = _keypoints(top) if top.has("keypoints_truth") else None
    return Capture(
        path=root,
        object_class=object_class,
        support_z_m=support_z_m,
        views=tuple(views),
        has_masks=tuple(has_masks),
        depth_faults=faults,
        T_world_base=T_world_base,
        keypoints_truth=truth,
        depth_std_given=tuple(std_given),
        sensor=sensor,
    )


def _keypoints(top: _Fields) -> Keypoints3D:
    k = top.sub("keypoints_truth")
    names = k.get("names")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise k.err("names", f"expected a list of keypoint names, got {names!r}")
    try:
        pos = np.asarray(k.get("positions_world"), dtype=np.float64).reshape(-1, 3)
        links = tuple((int(a), int(b)) for a, b in k.get("links"))
        return Keypoints3D(tuple(names), pos, links, np.ones(len(names)))
    except (TypeError, ValueError, InputError) as exc:
        raise CaptureError(f"{top.file}: field keypoints_truth: {exc}") from None


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _intrinsics_dict(i: CameraIntrinsics) -> dict[str, Any]:
    return {
        "width_px": i.width_px,
        "height_px": i.height_px,
        "fx_px": i.fx_px,
        "fy_px": i.fy_px,
        "cx_px": i.cx_px,
        "cy_px": i.cy_px,
    }


def _to_uint16(values_m: Float, scale_m: float, what: str) -> NDArray[np.uint16]:
    q = np.rint(np.asarray(values_m) / scale_m)
    if q.size and q.max() > _UINT16_MAX:
        raise InputError(
            f"write_capture: {what} up to {float(np.max(values_m)):.4g} m does not fit 16 bits "
            f"at {scale_m} m per unit (max {_UINT16_MAX * scale_m:.4g} m)"
        )
    return q.astype(np.uint16)


def write_capture(
    folder: str | os.PathLike[str],
    views: Sequence[RGBDView],
    object_class: str,
    support_z_m: float,
    *,
    T_world_base: Float | None = None,
    keypoints_truth: Keypoints3D | None = None,
    masks: bool = True,
    depth_std: bool = True,
    depth_scale_m: float = DEFAULT_DEPTH_SCALE_M,
    depth_std_scale_m: float = DEFAULT_STD_SCALE_M,
    sensor: DepthNoiseModel | None = None,
) -> Path:
    """Write ``views`` as a capture folder (frames and capture.json); returns the JSON's path.

    Depth is rounded to ``depth_scale_m`` (0.1 mm by default), so a capture loaded back gives
    the views up to that rounding. ``masks=False`` leaves the masks out (the loader then
    segments); ``depth_std=False`` leaves the std out (the loader uses the sensor model).
    """
    import cv2

    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    frames = []
    for v in views:
        name = v.camera.name
        entry: dict[str, Any] = {
            "name": name,
            "color": f"{name}_color.png",
            "depth": f"{name}_depth.png",
            "intrinsics": _intrinsics_dict(v.camera.intrinsics),
            "T_world_cam": np.asarray(v.camera.T_world_cam).tolist(),
        }
        cv2.imwrite(str(root / entry["color"]), np.ascontiguousarray(v.rgb[:, :, ::-1]))
        cv2.imwrite(str(root / entry["depth"]), _to_uint16(v.depth_m, depth_scale_m, "depth"))
        if masks:
            entry["mask"] = f"{name}_mask.png"
            cv2.imwrite(str(root / entry["mask"]), v.mask.astype(np.uint8) * 255)
        if depth_std:
            entry["depth_std"] = f"{name}_depth_std.png"
            std = np.sqrt(np.maximum(v.depth_var_m2, 0.0))
            std = np.minimum(std, _UINT16_MAX * depth_std_scale_m)  # grazing pixels: clip
            cv2.imwrite(str(root / entry["depth_std"]), _to_uint16(std, depth_std_scale_m, "std"))
        frames.append(entry)
    data: dict[str, Any] = {
        "format": CAPTURE_FORMAT,
        "version": CAPTURE_VERSION,
        "object_class": object_class,
        "support_plane": {"z_m": float(support_z_m)},
        "depth_scale_m": depth_scale_m,
        "depth_std_scale_m": depth_std_scale_m,
        "frames": frames,
    }
    if sensor is not None:
        data["sensor"] = {
            k: getattr(sensor, k) for k in DepthNoiseModel.__dataclass_fields__ if k != "enabled"
        }
    if T_world_base is not None:
        data["T_world_base"] = np.asarray(T_world_base).tolist()
    if keypoints_truth is not None:
        data["keypoints_truth"] = {
            "names": list(keypoints_truth.names),
            "positions_world": keypoints_truth.positions_world.tolist(),
            "links": [list(link) for link in keypoints_truth.links],
        }
    out = root / CAPTURE_FILE
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False))
    os.replace(tmp, out)
    return out
