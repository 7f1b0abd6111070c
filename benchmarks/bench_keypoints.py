"""Accuracy and speed of the hourglass keypoint detector on held-out instances, both engines.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/bench_keypoints.py [--seeds 10]
[--engines mujoco pybullet mujoco-randomised] [--weights FILE] [--json OUT]
[--figures docs/figures] [--objects generated|corpus] [--masks simulator|segment]``.

``--objects corpus`` measures on the corpus meshes no generator made whose specs annotate
their keypoints by hand (:data:`CORPUS`; each at a new pose per seed), ``--masks segment``
with the masks a default trial segments instead of the engine's.

For every class and seed 0..n-1 (random instances, never the training seeds >= 100000) the
object is placed as a trial places it (random yaw, +-3 cm on the tray), the engine settles it
and renders the four rig views at 640x360; the detector sees only the views and the class's
schema. Reported per engine, class and keypoint: the 3D error against the engine's ground truth
(median and 95th percentile, mm, over the keypoints reported), the share reported missing, and
the forward time per view (crop + network + peaks, 4 views in one batch, 1 CPU thread).
The engine ``mujoco-randomised`` is MuJoCo with the training data's appearance draws on the
held-out seeds: random part colours, random lights and random part textures (how robust the
detector is to what a real object may look like; the plain engines show the library's colours).
With ``--figures``, the first seed of every class that generates (brush seed 0 does not)
is drawn, in MuJoCo, to ``keypoints_<class>.png``: the
four views (zoomed on the crop the network saw) with the class's heatmaps overlaid (each scaled
to its own peak; the peak heights are the confidences, printed per view), the triangulated
skeleton reprojected (green; missing keypoints absent) and the ground truth (white crosses).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from taskgrasp_core.cameras import CameraRig  # noqa: E402
from taskgrasp_core.types import SceneLayout, SceneSpec  # noqa: E402
from taskgrasp_plugins.keypoints.hourglass.datagen import (  # noqa: E402
    class_keypoints,
    pose_on_tray,
    project,
    random_colours,
    random_lighting,
    random_textures,
)
from taskgrasp_plugins.keypoints.hourglass.detector import HourglassDetector  # noqa: E402
from taskgrasp_plugins.objects import library  # noqa: E402

LAYOUT = SceneLayout()


RANDOMISED = "mujoco-randomised"
ENGINES = ("mujoco", "pybullet", RANDOMISED)


def make_sim(engine: str) -> Any:
    """A backend with its default settings (``mujoco-randomised``: MuJoCo with part
    textures)."""
    if engine in ("mujoco", RANDOMISED):
        from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend

        return MujocoPandaBackend(part_textures=engine == RANDOMISED)
    from taskgrasp_plugins.simulators.pybullet_panda import PybulletPandaBackend

    return PybulletPandaBackend()


def randomise_appearance(sim: Any, n_parts: int, seed: int) -> None:
    """The training data's lights and part textures (its streams, an evaluation seed)."""
    sim.set_lighting(**random_lighting(sim.light_count(), np.random.default_rng((seed, 1))))
    sim.set_part_textures(random_textures(n_parts, np.random.default_rng((seed, 2))))


def figure(det: HourglassDetector, views: Any, schema: Any, kp: Any, truth: Any) -> np.ndarray:
    """Four zoomed views side by side: heatmaps, reprojected skeleton, ground truth."""
    d2 = det.detect_2d(views, schema)
    tiles = []
    for v, d in zip(views, d2, strict=True):
        c = d.crop
        side = 256
        # Zoom on the crop window (as the network saw it), at 256 px.
        s = side / c.side_px
        A = np.array([[s, 0, -(c.x0_px - 0.5) * s - 0.5], [0, s, -(c.y0_px - 0.5) * s - 0.5]])
        img = cv2.warpAffine(v.rgb, A, (side, side), flags=cv2.INTER_LINEAR)
        # Each keypoint's map scaled to its own peak, so that low-confidence peaks show too.
        hm = d.heatmaps.clip(0, None)
        heat = (hm / np.maximum(hm.max(axis=(1, 2), keepdims=True), 1e-6)).max(axis=0)
        heat = cv2.resize(heat, (side, side), interpolation=cv2.INTER_LINEAR)
        colour = cv2.applyColorMap((255 * heat).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1]
        alpha = (0.65 * heat)[..., None]
        img = (img * (1 - alpha) + colour * alpha).astype(np.uint8)

        def to_tile(uv: np.ndarray, A: np.ndarray = A) -> np.ndarray:
            return np.asarray(uv) @ A[:, :2].T + A[:, 2]

        if len(kp.names):
            uv, _ = project(v.camera, kp.positions_world)
            t = to_tile(uv)
            for a, b in kp.links:
                pa, pb = (int(round(x)) for x in t[a]), (int(round(x)) for x in t[b])
                cv2.line(img, tuple(pa), tuple(pb), (0, 255, 0), 2, cv2.LINE_AA)
            for p in t:
                cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 4, (0, 255, 0), -1)
        uv_t, _ = project(v.camera, truth.positions_world)
        for p in to_tile(uv_t):
            cv2.drawMarker(
                img, (int(round(p[0])), int(round(p[1]))), (255, 255, 255), cv2.MARKER_CROSS, 10, 1
            )
        label = f"{v.camera.name} conf " + " ".join(f"{c:.2f}" for c in d.confidence)
        cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        tiles.append(img)
    out = np.hstack(tiles)
    bar = np.zeros((24, out.shape[1], 3), np.uint8)
    miss = ", ".join(f"{n}: missing" for n in kp.missing) or "all found"
    cv2.putText(
        bar,
        f"{schema.class_name}: {miss}",
        (6, 17),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (255, 255, 255),
        1,
    )
    return np.vstack([bar, out])


# The corpus meshes no generator made whose specs annotate the keypoints (docs/objects.md,
# "Mesh corpus"): one object each, placed at a new pose per seed.
CORPUS_SPECS = Path(__file__).resolve().parents[1] / "tests" / "data" / "corpus" / "specs"
CORPUS = ("mug", "jug", "ladle", "mallet", "screwdriver", "scrub_brush", "dustpan")


def objects_of(kind: str, seeds: int) -> list[tuple[str, str, list[tuple[int, Any]]]]:
    """(row name, class, [(seed, object)]) per row: ``generated`` = the library's random
    instances of every class at seeds 0..n-1; ``corpus`` = each corpus spec, posed by seed."""
    rows: list[tuple[str, str, list[tuple[int, Any]]]] = []
    if kind == "corpus":
        from taskgrasp_plugins.objects.mesh_spec import load_mesh_object

        for name in CORPUS:
            obj = load_mesh_object(spec=str(CORPUS_SPECS / f"{name}.yaml"))
            rows.append((name, obj.class_name, [(seed, obj) for seed in range(seeds)]))
        return rows
    for cls in library.CLASSES:
        objs = []
        for seed in range(seeds):
            try:
                objs.append((seed, getattr(library, f"make_{cls}")(instance="random", seed=seed)))
            except Exception as err:  # a generator failure is not the detector's
                print(f"{cls} seed {seed}: object generation failed: {err}")
        rows.append((cls, cls, objs))
    return rows


def segmented(views: Any) -> Any:
    """The views with masks segmented as a trial's are (docs/capture.md)."""
    from taskgrasp_core.config import SourceChoice
    from taskgrasp_core.pipeline import segmented_views, tray_floor_xy

    out, _ = segmented_views(views, LAYOUT.support_z_m, SourceChoice(), tray_floor_xy(LAYOUT))
    return out


def run(
    engines: list[str],
    seeds: int,
    weights: str,
    figures: Path | None,
    objects: str = "generated",
    masks: str = "simulator",
    **settings: Any,
) -> dict[str, Any]:
    """Measure; returns {engine: {row: {keypoint: {...}}}, "forward_ms_per_view": ...}.

    Rows are classes (``objects="generated"``) or corpus meshes (``"corpus"``); ``masks`` is
    ``simulator`` (the engine's truth) or ``segment`` (as a default trial's). ``settings``
    are detector keywords (keys of conf/keypoints/hourglass.yaml); None keeps the
    detector's default."""
    settings = {k: v for k, v in settings.items() if v is not None}
    det = HourglassDetector(weights=weights, **settings)
    rig = CameraRig()
    cams = rig.cameras(LAYOUT)
    out: dict[str, Any] = {
        "seeds": seeds,
        "model": str(det.model_file.path),
        "settings": settings,
        "objects": objects,
        "masks": masks,
    }
    fwd: list[float] = []
    names = class_keypoints()
    rows = objects_of(objects, seeds)
    for engine in engines:
        sim = make_sim(engine)
        res: dict[str, Any] = {}
        try:
            for row_name, cls, objs in rows:
                errs: dict[str, list[float]] = {}
                missing: dict[str, int] = {}
                reasons: dict[str, list[str]] = {}
                n = 0
                for seed, obj in objs:
                    rng = np.random.default_rng(seed)
                    if engine == RANDOMISED:
                        colours = random_colours(len(obj.part_names), np.random.default_rng(seed))
                        obj = dataclasses.replace(obj, part_rgba=colours)
                    sim.reset(SceneSpec(LAYOUT, obj, pose_on_tray(obj, LAYOUT, rng, 0.03)), seed)
                    if engine == RANDOMISED:
                        randomise_appearance(sim, len(obj.part_names), seed)
                    views = sim.render(cams)
                    if masks == "segment":
                        views = segmented(views)
                    truth = sim.keypoints_world()
                    schema = obj.keypoint_schema
                    t0 = time.perf_counter()
                    det.detect_2d(views, schema)
                    fwd.append(1000 * (time.perf_counter() - t0) / len(views))
                    kp = det.detect(views, schema)
                    n += 1
                    for name in schema.names:
                        if name in kp.missing:
                            missing[name] = missing.get(name, 0) + 1
                            reasons.setdefault(name, []).append(kp.missing[name])
                        else:
                            e = np.linalg.norm(kp.position(name) - truth.position(name))
                            errs.setdefault(name, []).append(1000 * float(e))
                    if figures is not None and engine == "mujoco" and n == 1:
                        figures.mkdir(parents=True, exist_ok=True)
                        img = figure(det, views, schema, kp, truth)
                        cv2.imwrite(str(figures / f"keypoints_{row_name}.png"), img[..., ::-1])
                row = {}
                for name in names[cls]:
                    e = errs.get(name, [])
                    row[name] = {
                        "median_mm": float(np.median(e)) if e else None,
                        "p95_mm": float(np.percentile(e, 95)) if e else None,
                        "missing_share": missing.get(name, 0) / max(n, 1),
                        "n": n,
                        "reasons": sorted(set(reasons.get(name, [])))[:3],
                    }
                allerr = [x for v in errs.values() for x in v]
                row["_all"] = {
                    "median_mm": float(np.median(allerr)) if allerr else None,
                    "p95_mm": float(np.percentile(allerr, 95)) if allerr else None,
                    "missing_share": sum(missing.values()) / max(n * len(names[cls]), 1),
                    "n": n,
                }
                res[row_name] = row
                print(engine, row_name, json.dumps(row["_all"]), flush=True)
        finally:
            sim.close()
        out[engine] = res
    out["forward_ms_per_view"] = {
        "median": float(np.median(fwd)),
        "p95": float(np.percentile(fwd, 95)),
    }
    return out


def table(result: dict[str, Any], engines: list[str]) -> str:
    """Markdown table: engine, class (or corpus mesh), keypoint, median, p95, missing."""
    lines = [
        "| engine | object | keypoint | median (mm) | p95 (mm) | missing |",
        "|---|---|---|---|---|---|",
    ]
    fmt = lambda x: "-" if x is None else f"{x:.1f}"  # noqa: E731
    for engine in engines:
        for cls, row in result[engine].items():
            for name, r in row.items():
                label = "**all**" if name == "_all" else name
                lines.append(
                    f"| {engine} | {cls} | {label} | {fmt(r['median_mm'])} | {fmt(r['p95_mm'])} "
                    f"| {100 * r['missing_share']:.0f} % |"
                )
    return "\n".join(lines)


def main() -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--engines", nargs="+", default=["mujoco", "pybullet"], choices=ENGINES)
    p.add_argument("--weights", default="")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--figures", type=Path, default=None)
    p.add_argument("--min-confidence", type=float, default=None)
    p.add_argument("--reprojection-gate-px", type=float, default=None)
    p.add_argument("--depth-check-m", type=float, default=None)
    p.add_argument("--objects", choices=("generated", "corpus"), default="generated")
    p.add_argument("--masks", choices=("simulator", "segment"), default="simulator")
    a = p.parse_args()
    import torch

    torch.set_num_threads(1)
    result = run(
        a.engines,
        a.seeds,
        a.weights,
        a.figures,
        objects=a.objects,
        masks=a.masks,
        min_confidence=a.min_confidence,
        reprojection_gate_px=a.reprojection_gate_px,
        depth_check_m=a.depth_check_m,
    )
    print(table(result, a.engines))
    print(f"forward per view: {result['forward_ms_per_view']}")
    if a.json:
        a.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
