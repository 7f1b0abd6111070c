"""Training data for the hourglass detector: domain-randomised MuJoCo renders of the library.

Run ``python -m taskgrasp_plugins.keypoints.hourglass.datagen --out DIR --scenes N``. Each scene
is one random instance (``instance="random"``, seed ``seed0 + i`` with ``seed0 >= 100000`` so
that training never sees the evaluation seeds 0-999) of a class drawn in turn, with

- a random scale in ``scale_range``, yaw in [-180, 180) degrees and xy offset on the tray,
- random part colours (uniform hue, saturation in [0.2, 1], value in [0.25, 1]) in place of
  ``ObjectModel.part_rgba``,
- ``views_per_scene`` cameras: the four rig views (``CameraRig()``) with azimuth, radius,
  height and target jittered, then extra views at random azimuths,
- the backend's sensor noise (``sim.depth_noise`` defaults) on the depth,
- with ``lighting`` (on by default), random lights per scene (:func:`random_lighting`: each
  of the scene's directional lights turned to a random downward direction and dimmed or
  brightened, the headlight's ambient and diffuse levels drawn), from a stream of its own so
  the other draws of a seed do not change with it.

- with ``textures`` > 0 (0.6 by default), that share of the parts painted with a random
  pattern (:func:`random_texture`: stripes, checks, blotches, grain or wood rings between two
  random colours, mapped on the part's two main axes), the rest plain, from a stream of its own.

The trainer also jitters brightness, contrast and colour balance of the crops (see
:mod:`.train`).

Format: ``DIR/manifest.json`` (classes, keypoint names, settings, shard list) and NPZ shards
``DIR/shard_XXXX.npz``, one row per (scene, view) crop, with arrays

- ``rgb`` (N, S, S, 3) uint8, ``mask`` (N, S, S) uint8, ``depth_m`` (N, S, S) float16: the crop
  (see :mod:`.crop`; ``S`` = ``crop_px``),
- ``class_index`` (N,) int16 into ``manifest["classes"]``; ``seed`` (N,) int64 object seed,
- ``keypoints_px`` (N, K_max, 2) float32 crop pixels (rows past the class's K are 0),
- ``visibility`` (N, K_max) int8: 2 visible, 1 self-occluded (the rendered depth at the
  projected pixel is more than ``occlusion_tol_m`` in front of the keypoint), 0 outside the
  crop or no such keypoint,
- ``crop`` (N, 3) float32 ``x0_px, y0_px, side_px``; ``K`` (N, 3, 3); ``T_world_cam`` (N, 4, 4);
  ``keypoints_world`` (N, K_max, 3) float64.
"""

from __future__ import annotations

import argparse
import colorsys
import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.geometry import invert, look_at, make_pose, rot_z, transform_points
from taskgrasp_core.types import (
    CameraIntrinsics,
    CameraSpec,
    ObjectModel,
    RGBDView,
    SceneLayout,
    SceneSpec,
)
from taskgrasp_plugins.keypoints.hourglass.crop import cut, object_crop

MIN_TRAIN_SEED = 100_000


def class_keypoints() -> dict[str, tuple[str, ...]]:
    """Keypoint names of every library class, in the library's class order."""
    from taskgrasp_plugins.objects import library

    return {c: tuple(getattr(library, f"make_{c}")().keypoint_names) for c in library.CLASSES}


def project(cam: CameraSpec, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) world points -> (N, 2) image pixels and (N,) depth along the optical axis, m."""
    p = transform_points(invert(cam.T_world_cam), points_world)
    i = cam.intrinsics
    z = p[:, 2]
    u = i.fx_px * p[:, 0] / z + i.cx_px
    v = i.fy_px * p[:, 1] / z + i.cy_px
    return np.stack([u, v], axis=1), z


def visibility_labels(
    view: RGBDView, uv: np.ndarray, z_m: np.ndarray, occlusion_tol_m: float
) -> np.ndarray:
    """2 where the keypoint is seen, 1 where a surface lies more than ``occlusion_tol_m`` in
    front of it (median of the valid depths in a 5x5 window, robust to dropouts), 0 outside."""
    h, w = view.depth_m.shape
    out = np.zeros(len(uv), dtype=np.int8)
    for k, ((u, v), z) in enumerate(zip(uv, z_m, strict=True)):
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < w and 0 <= iv < h) or z <= 0:
            continue
        win = view.depth_m[max(iv - 2, 0) : iv + 3, max(iu - 2, 0) : iu + 3]
        d = win[win > 0]
        seen = len(d) == 0 or float(np.median(d)) >= z - occlusion_tol_m
        out[k] = 2 if seen else 1
    return out


def random_colours(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 4) RGBA part colours."""
    out = np.ones((n, 4))
    for i in range(n):
        out[i, :3] = colorsys.hsv_to_rgb(
            rng.uniform(), rng.uniform(0.2, 1.0), rng.uniform(0.25, 1.0)
        )
    return out


TEXTURE_PATTERNS = ("stripes", "checker", "blotches", "grain", "wood")


def random_texture(side_px: int, rng: np.random.Generator) -> np.ndarray:
    """(side, side, 3) uint8 pattern between two random colours: stripes or checks of a
    random period and angle, smooth blotches, fine grain (moulded or rubber surfaces) or
    wood-like rings, each picked with equal chance."""
    kind = TEXTURE_PATTERNS[int(rng.integers(len(TEXTURE_PATTERNS)))]
    c1, c2 = random_colours(2, rng)[:, :3]
    if kind == "grain":  # one colour with a little brightness noise
        c2 = c1 * rng.uniform(0.5, 0.85)
    y, x = np.mgrid[0:side_px, 0:side_px] / side_px
    angle = rng.uniform(0.0, np.pi)
    along = x * np.cos(angle) + y * np.sin(angle)
    across = -x * np.sin(angle) + y * np.cos(angle)
    period = rng.uniform(0.06, 0.5)
    if kind == "stripes":
        t = (np.mod(along / period, 1.0) < rng.uniform(0.2, 0.8)).astype(np.float64)
    elif kind == "checker":
        t = np.mod(np.floor(along / period) + np.floor(across / period), 2.0)
    elif kind in ("blotches", "wood"):
        cells = int(rng.integers(3, 9))
        t = cv2.resize(
            rng.uniform(size=(cells, cells)), (side_px, side_px), interpolation=cv2.INTER_CUBIC
        )
        if kind == "wood":
            t = 0.5 + 0.5 * np.sin(2.0 * np.pi * (along / period + 1.5 * t))
        t = np.clip(t, 0.0, 1.0)
    else:
        t = rng.uniform(size=(side_px, side_px))
    image = (1.0 - t[..., None]) * c1 + t[..., None] * c2
    return np.clip(np.round(255.0 * image), 0, 255).astype(np.uint8)


def random_textures(
    n_parts: int, rng: np.random.Generator, fraction: float = 0.6, side_px: int = 64
) -> list[np.ndarray | None]:
    """Per part, a :func:`random_texture` with probability ``fraction``, else None (the part
    keeps its plain random colour); for :meth:`MujocoPandaBackend.set_part_textures`."""
    return [
        random_texture(side_px, rng) if rng.uniform() < fraction else None for _ in range(n_parts)
    ]


def random_lighting(n_lights: int, rng: np.random.Generator) -> dict[str, Any]:
    """Random lights for :meth:`MujocoPandaBackend.set_lighting`: directions within 70 degrees
    of straight down, diffuse levels in [0.05, 0.7], headlight ambient in [0.1, 0.5] and
    diffuse in [0.05, 0.45]."""
    tilt = np.radians(rng.uniform(0.0, 70.0, n_lights))
    az = rng.uniform(0.0, 2.0 * np.pi, n_lights)
    directions = np.column_stack(
        [np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)]
    )
    return dict(
        directions=directions,
        diffuse=rng.uniform(0.05, 0.7, n_lights),
        ambient=float(rng.uniform(0.1, 0.5)),
        headlight=float(rng.uniform(0.05, 0.45)),
    )


def jittered_cameras(
    layout: SceneLayout,
    rig: CameraRig,
    n_views: int,
    rng: np.random.Generator,
    aim_world: np.ndarray | None = None,
    render_px: int | None = None,
) -> list[CameraSpec]:
    """The rig's views with jittered azimuth (+-15 deg), radius (+-0.05 m), height (+-0.06 m)
    and target (+-0.03 m), then extra views at uniform azimuths.

    With ``render_px``, each camera keeps the rig's focal length (so the object has the size in
    pixels it has in the rig's images) but renders only a ``render_px`` square around
    ``aim_world`` (the object's centre): the same crops for a fraction of the pixels.
    """
    cx, cy = layout.tray_center_xy_m
    intr = rig.intrinsics
    if render_px is not None:
        c = (render_px - 1) / 2.0
        intr = CameraIntrinsics(render_px, render_px, intr.fx_px, intr.fy_px, c, c)
    out = []
    for i in range(n_views):
        if i < rig.n_views:
            az = rig.first_azimuth_deg + 360.0 * i / rig.n_views + rng.uniform(-15, 15)
        else:
            az = rng.uniform(0, 360)
        a = math.radians(az)
        r = rig.radius_m + rng.uniform(-0.05, 0.05)
        eye = np.array(
            [
                cx + r * math.cos(a),
                cy + r * math.sin(a),
                layout.support_z_m + rig.height_m + rng.uniform(-0.06, 0.06),
            ]
        )
        target = np.array([cx, cy, layout.support_z_m + rig.target_height_m])
        if aim_world is not None:
            target = np.asarray(aim_world, dtype=np.float64)
        target = target + rng.uniform(-0.03, 0.03, 3)
        out.append(CameraSpec(f"view{i}", intr, look_at(eye, target)))
    return out


def pose_on_tray(
    obj: ObjectModel, layout: SceneLayout, rng: np.random.Generator, xy_jitter_m: float
) -> np.ndarray:
    """Random yaw and xy offset, footprint centred, lowest vertex 2 mm above the tray floor
    (the recipe of :func:`taskgrasp_core.pipeline.initial_object_pose` without its wall
    check: training scenes may lean an object on the tray's wall, which only adds variety)."""
    R = rot_z(math.radians(rng.uniform(-180.0, 180.0)))
    V = obj.vertices_obj @ R.T
    jit = rng.uniform(-xy_jitter_m, xy_jitter_m, 2)
    centre = 0.5 * (V[:, :2].min(axis=0) + V[:, :2].max(axis=0))
    cx, cy = layout.tray_center_xy_m
    t = (
        cx + jit[0] - centre[0],
        cy + jit[1] - centre[1],
        layout.support_z_m - V[:, 2].min() + 0.002,
    )
    return make_pose(R, t)


def generate(
    out_dir: Path,
    n_scenes: int,
    *,
    seed0: int = MIN_TRAIN_SEED,
    views_per_scene: int = 6,
    crop_px: int = 128,
    pad_frac: float = 0.15,
    scale_range: tuple[float, float] = (0.85, 1.15),
    xy_jitter_m: float = 0.08,
    occlusion_tol_m: float = 0.03,
    shard_scenes: int = 50,
    width_px: int = 640,
    height_px: int = 360,
    render_px: int | None = 320,
    max_minutes: float | None = None,
    lighting: bool = True,
    textures: float = 0.6,
) -> dict[str, Any]:
    """Render ``n_scenes`` scenes into ``out_dir`` (see the module docstring); resumes after the
    last complete shard. Returns the manifest."""
    if seed0 < MIN_TRAIN_SEED:
        raise ConfigError(
            f"datagen --seed0: must be >= {MIN_TRAIN_SEED} (evaluation uses 0-999), got {seed0}"
        )
    if not 0.0 <= textures <= 1.0:
        raise ConfigError(f"datagen --textures: a share of parts in [0, 1], got {textures}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    from taskgrasp_plugins.objects import library
    from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend
    from taskgrasp_plugins.simulators.mujoco_scene import PART_TEXTURE_PX

    out_dir.mkdir(parents=True, exist_ok=True)
    kp = class_keypoints()
    classes = list(kp)
    k_max = max(len(v) for v in kp.values())
    settings = dict(
        seed0=seed0,
        views_per_scene=views_per_scene,
        crop_px=crop_px,
        pad_frac=pad_frac,
        scale_range=list(scale_range),
        xy_jitter_m=xy_jitter_m,
        occlusion_tol_m=occlusion_tol_m,
        width_px=width_px,
        height_px=height_px,
        render_px=render_px,
        lighting=lighting,
        textures=textures,
        simulator="mujoco",
    )
    manifest_path = out_dir / "manifest.json"
    manifest: dict[str, Any] = {
        "format": "taskgrasp-keypoint-crops/1",
        "classes": classes,
        "keypoints": {c: list(v) for c, v in kp.items()},
        "settings": settings,
        "shards": [],
        "seconds": 0.0,
    }
    if manifest_path.exists():
        manifest = json.loads(manifest_path.read_text())
    manifest["seconds_before"] = float(manifest.get("seconds", 0.0))
    done_scenes = sum(s["scenes"] for s in manifest["shards"])
    layout = SceneLayout()
    rig = CameraRig(width_px=width_px, height_px=height_px)
    sim = MujocoPandaBackend(settle_time_s=0.5, part_textures=textures > 0)
    t_start = time.time()
    rows: dict[str, list[Any]] = {}
    shard_first = done_scenes
    try:
        for i in range(done_scenes, n_scenes):
            if max_minutes is not None and time.time() - t_start > 60 * max_minutes:
                break
            seed = seed0 + i
            rng = np.random.default_rng(seed)
            cls = classes[i % len(classes)]
            scale = float(rng.uniform(*scale_range))
            try:
                obj = getattr(library, f"make_{cls}")(instance="random", seed=seed, scale=scale)
                colours = random_colours(len(obj.part_names), rng)
                obj = dataclasses.replace(obj, part_rgba=colours)
                T = pose_on_tray(obj, layout, rng, xy_jitter_m)
                state = sim.reset(SceneSpec(layout, obj, T), seed)
                if lighting:
                    n_lights = sim.light_count()
                    sim.set_lighting(**random_lighting(n_lights, np.random.default_rng((seed, 1))))
                if textures > 0:
                    sim.set_part_textures(
                        random_textures(
                            len(obj.part_names),
                            np.random.default_rng((seed, 2)),
                            textures,
                            PART_TEXTURE_PX,
                        )
                    )
            except Exception as err:  # a generator, reach or divergence failure: skip the draw
                print(f"scene {i} ({cls}, seed {seed}) skipped: {err}", flush=True)
                continue
            kw = transform_points(state.T_world_obj, obj.keypoints_obj)
            V = transform_points(state.T_world_obj, obj.vertices_obj)
            aim = 0.5 * (V.min(axis=0) + V.max(axis=0))
            cams = jittered_cameras(layout, rig, views_per_scene, rng, aim, render_px)
            for view in sim.render(cams):
                if view.mask.sum() < 20:
                    continue
                crop = object_crop(view, crop_px, pad_frac * rng.uniform(0.7, 1.5))
                rgb, mask, depth = cut(view, crop)
                uv, z = project(view.camera, kw)
                vis = visibility_labels(view, uv, z, occlusion_tol_m)
                uvc = crop.to_crop(uv)
                inside = np.all((uvc >= -0.5) & (uvc <= crop_px - 0.5), axis=1)
                vis = np.where(inside, vis, 0).astype(np.int8)
                for key, val in (
                    ("rgb", rgb),
                    ("mask", mask),
                    ("depth_m", depth.astype(np.float16)),
                    ("class_index", np.int16(classes.index(cls))),
                    ("seed", np.int64(seed)),
                    ("keypoints_px", _pad(uvc.astype(np.float32), k_max)),
                    ("visibility", _pad(vis, k_max)),
                    ("crop", np.array([crop.x0_px, crop.y0_px, crop.side_px], np.float32)),
                    ("K", view.camera.intrinsics.K),
                    ("T_world_cam", view.camera.T_world_cam),
                    ("keypoints_world", _pad(kw, k_max)),
                ):
                    rows.setdefault(key, []).append(val)
            if (i + 1 - shard_first) >= shard_scenes or i == n_scenes - 1:
                _write_shard(out_dir, manifest, rows, i + 1 - shard_first, t_start)
                rows, shard_first = {}, i + 1
                print(
                    f"datagen: {i + 1}/{n_scenes} scenes, {manifest['seconds']:.0f} s", flush=True
                )
    finally:
        if rows:
            _write_shard(out_dir, manifest, rows, i + 1 - shard_first, t_start)
        sim.close()
    return manifest


def _pad(a: np.ndarray, k_max: int) -> np.ndarray:
    """Rows of ``a`` padded with zeros to ``k_max`` (classes have 2 or 3 keypoints)."""
    return np.concatenate([a, np.zeros((k_max - len(a), *a.shape[1:]), dtype=a.dtype)])


def _write_shard(
    out_dir: Path, manifest: dict[str, Any], rows: dict[str, list[Any]], scenes: int, t0: float
) -> None:
    name = f"shard_{len(manifest['shards']):04d}.npz"
    np.savez(out_dir / name, **{k: np.stack(v) for k, v in rows.items()})
    # Seconds of all sessions: the earlier ones, plus this one so far.
    manifest["seconds"] = float(manifest["seconds_before"]) + (time.time() - t0)
    manifest["shards"].append({"file": name, "scenes": scenes, "rows": len(rows["rgb"])})
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=1))


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m taskgrasp_plugins.keypoints.hourglass.datagen``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--scenes", type=int, default=1200)
    p.add_argument("--seed0", type=int, default=MIN_TRAIN_SEED)
    p.add_argument("--views-per-scene", type=int, default=6)
    p.add_argument("--crop-px", type=int, default=128)
    p.add_argument("--render-px", type=int, default=320, help="0: full rig images")
    p.add_argument("--max-minutes", type=float, default=None)
    p.add_argument(
        "--fixed-lighting", action="store_true", help="keep the scene's lights (no randomising)"
    )
    p.add_argument(
        "--textures",
        type=float,
        default=0.6,
        help="share of parts painted with a random pattern (0: plain colours only)",
    )
    a = p.parse_args(argv)
    generate(
        a.out,
        a.scenes,
        seed0=a.seed0,
        views_per_scene=a.views_per_scene,
        crop_px=a.crop_px,
        render_px=a.render_px or None,
        max_minutes=a.max_minutes,
        lighting=not a.fixed_lighting,
        textures=a.textures,
    )


if __name__ == "__main__":
    main()
