"""Built-in trial observers: result.json, cloud.ply (coloured by score) and scene.png.

Registered through the same entry-point group as every other plugin, so a user can block or
replace them. ``RESULT_SCHEMA_VERSION`` changes whenever a key of result.json changes. Every file
is written to a temporary file and renamed (:mod:`taskgrasp_core.files`): a full disk or a kill
leaves the old file or none, never a cut one, and result.json is strict JSON.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.files import clean_for_json, write_atomic
from taskgrasp_core.geometry import invert, transform_points
from taskgrasp_core.hands import hand_points_world
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.records import TrialRecord
from taskgrasp_core.types import CameraSpec, Grasp, Keypoints3D, ScoredGrasp

RESULT_SCHEMA_VERSION = 5
log = logging.getLogger("taskgrasp")


def _list(a: Any) -> Any:
    return None if a is None else np.asarray(a, dtype=np.float64).round(6).tolist()


def _score(sg: ScoredGrasp | None, symbols: Mapping[str, str]) -> dict[str, Any] | None:
    """Score breakdown: each criterion under the paper's symbol its plugin declares (P1, P2,
    P3; ``paper_symbol``), the total, and every term by criterion name."""
    if sg is None:
        return None
    out: dict[str, Any] = {s: None for s in sorted(set(symbols.values())) if s.startswith("P")}
    for name, value in sg.terms.items():
        out[symbols.get(name, name)] = value
    out["total"] = sg.total
    out["by_criterion"] = dict(sg.terms)
    return out


def _skeleton(kp: Keypoints3D | None) -> dict[str, Any] | None:
    if kp is None:
        return None
    return {n: _list(p) for n, p in zip(kp.names, kp.positions_world, strict=True)}


def _verdict(v: Any) -> dict[str, Any] | None:
    if v is None:
        return None
    return {
        "suitable": bool(v.suitable),
        "reason": v.reason,
        "contact_parts": list(v.contact_parts),
    }


def _task_model(record: TrialRecord) -> dict[str, Any] | None:
    s = record.settings
    if s.task_model is None:
        return None
    ts = record.task_scores
    return {
        "provider": s.task_model.name,
        "model": None if ts is None else ts.model,
        "requested": s.task_model_name,
        "seeds": s.seeds,
        "frames": None if ts is None else dict(ts.frames),
        "notes": [] if ts is None else list(ts.notes),
        "exemplar": None if ts is None else dict(ts.exemplar),
        "unavailable": record.task_scores_note,
    }


def _grasp(g: Grasp | None) -> dict[str, Any] | None:
    if g is None:
        return None
    return {
        "T_world_gripper": _list(g.T_world_gripper),
        "amplitudes": _list(g.amplitudes),
        "joint_positions": _list(g.joint_positions),
        "pregrasp_amplitudes": None
        if g.pregrasp_amplitudes is None
        else _list(g.pregrasp_amplitudes),
        "pregrasp_joint_positions": None
        if g.pregrasp_joint_positions is None
        else _list(g.pregrasp_joint_positions),
        "contact_links": list(g.contact_links),
        "contact_fingers": list(g.contact_fingers),
        "contacts_world": _list(g.contacts_world),
        "contact_normals_world": _list(g.contact_normals_world),
        "finger_directions_world": _list(g.finger_directions_world),
        "seed_index": g.seed_index,
    }


def _observed_class(record: TrialRecord) -> str:
    """The class the observation source gave (a capture's), else the configured object."""
    obs = record.observation
    return obs.schema.class_name if obs is not None else record.settings.object.name


def result_dict(record: TrialRecord) -> dict[str, Any]:
    """The content of result.json (see docs/results.md for every key)."""
    s = record.settings
    obj = record.object
    ex = record.execution
    suit = record.suitability
    return {
        "schema_version": RESULT_SCHEMA_VERSION,
        "status": record.status,
        "error": record.error,
        "error_stage": record.error_stage,
        "object": {
            "class": obj.class_name if obj else _observed_class(record),
            "instance": obj.instance if obj else s.object.instance,
            "scale": record.scale,
            "T_world_obj_initial": _list(record.T_world_obj_initial),
            "T_world_obj_rest": None if record.scene is None else _list(record.scene.T_world_obj),
        },
        "task": s.task,
        "source": s.source.name,
        "executor": s.executor,
        "sim": s.sim.name,
        "gripper": record.gripper.name if record.gripper is not None else s.gripper.name,
        "fusion": s.fusion.name,
        "keypoints_detector": s.keypoints.name,
        "seed": s.seed,
        "task_model": _task_model(record),
        "grasp": _grasp(record.best.grasp if record.best else None),
        "score": _score(record.best, record.criterion_symbols),
        "candidates": {
            "seeds": record.n_seeds,
            "closed": record.n_closed,
            "accepted": len(record.candidates),
            "rejected": dict(sorted(record.rejected.items())),
            "refined": record.n_refined,
        },
        "execution": None
        if ex is None
        else {
            "stable": ex.stable,
            "final_height_m": round(ex.final_height_m, 6),
            "failed": ex.failed,
            "reason": ex.reason,
            "finger_contacts_obj": _list(ex.finger_contacts_obj),
            "phase_times_s": dict(ex.phase_times_s),
        },
        "task_suitable": None if suit is None else bool(suit.suitable),
        "suitability": None
        if suit is None
        else {"reason": suit.reason, "contact_parts": list(suit.contact_parts)},
        "judgements": {t: _verdict(v) for t, v in record.judgements.items()},
        "contacts_from": record.contacts_from,
        "keypoints_source": record.keypoints_source,
        "keypoints": _skeleton(record.keypoints),
        "keypoints_confidence": None
        if record.keypoints is None
        else dict(zip(record.keypoints.names, record.keypoints.confidence.tolist(), strict=True)),
        "keypoints_missing": None if record.keypoints is None else dict(record.keypoints.missing),
        "keypoints_truth": _skeleton(record.keypoints_truth),
        "cloud_points": 0 if record.cloud is None else len(record.cloud),
        "masks_from": None if record.observation is None else record.observation.masks_from,
        "mask_iou": None if record.observation is None else dict(record.observation.mask_iou),
        "depth_faults": None
        if record.observation is None
        else {k: dict(v) for k, v in record.observation.depth_faults.items()},
        "realism": dict(record.realism),
        "timings_s": {k: round(v, 4) for k, v in record.timings_s.items()},
        "config": s.config,
        "nonfinite_values": [],  # filled by result_json: keys whose NaN/inf became null
    }


def failure_result(config: Mapping[str, Any], stage: str, error: str) -> dict[str, Any]:
    """A result.json for a job that failed before (or around) its trial, with no record: the
    keys of :func:`result_dict`, ``status: error``, ``stage`` and ``error``, names taken from
    ``config`` where it has them (``"unknown"`` where not), every measurement null."""

    def name(group: str, key: str = "name") -> str:
        node = config.get(group)
        value = node.get(key) if isinstance(node, Mapping) else None
        return str(value) if value is not None else "unknown"

    seed = config.get("seed")
    return {
        "schema_version": RESULT_SCHEMA_VERSION,
        "status": "error",
        "error": error,
        "error_stage": stage,
        "object": {
            "class": name("object"),
            "instance": name("object", "instance"),
            "scale": None,
            "T_world_obj_initial": None,
            "T_world_obj_rest": None,
        },
        "task": name("task"),
        "source": name("source"),
        "executor": name("executor"),
        "sim": name("sim"),
        "gripper": name("gripper"),
        "fusion": name("fusion"),
        "keypoints_detector": name("keypoints"),
        "seed": seed if isinstance(seed, int) else None,
        "task_model": None,
        "grasp": None,
        "score": None,
        "candidates": None,
        "execution": None,
        "task_suitable": None,
        "suitability": None,
        "judgements": {},
        "contacts_from": None,
        "keypoints_source": None,
        "keypoints": None,
        "keypoints_confidence": None,
        "keypoints_missing": None,
        "keypoints_truth": None,
        "cloud_points": 0,
        "masks_from": None,
        "mask_iou": None,
        "depth_faults": None,
        "realism": {},
        "timings_s": {},
        "config": dict(config),
        "nonfinite_values": [],
    }


def point_scores(record: TrialRecord) -> NDArray[np.float64]:
    """Per-point colour value: the best total score of candidates seeded at each point,
    spread to neighbours within 1 cm; 0 elsewhere."""
    assert record.cloud is not None
    pts = record.cloud.points_world
    values = np.zeros(len(pts))
    for c in record.candidates:
        i = c.grasp.seed_index
        if 0 <= i < len(pts):
            values[i] = max(values[i], c.total)
    seeded = np.flatnonzero(values > 0)
    if len(seeded):
        from scipy.spatial import cKDTree

        d, j = cKDTree(pts[seeded]).query(pts, distance_upper_bound=0.01)
        near = np.isfinite(d)
        values[near] = np.maximum(values[near], values[seeded[j[near]]])
    return values


def write_ply(
    path: Path,
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    colours: NDArray[np.uint8],
    scalar: NDArray[np.float64],
) -> None:
    """ASCII PLY with positions, normals, RGB and a per-vertex ``score`` property."""
    header = "\n".join(
        [
            "ply",
            "format ascii 1.0",
            f"element vertex {len(points)}",
            "property float x",
            "property float y",
            "property float z",
            "property float nx",
            "property float ny",
            "property float nz",
            "property uchar red",
            "property uchar green",
            "property uchar blue",
            "property float score",
            "end_header",
        ]
    )
    rows = [
        f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {n[0]:.4f} {n[1]:.4f} {n[2]:.4f} "
        f"{c[0]} {c[1]} {c[2]} {s:.4f}"
        for p, n, c, s in zip(points, normals, colours, scalar, strict=True)
    ]
    write_atomic(path, header + "\n" + "\n".join(rows) + "\n")


def colormap(values: NDArray[np.float64]) -> NDArray[np.uint8]:
    """Blue (0) to red (1) through green, as (N, 3) uint8 RGB."""
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    r = np.clip(2 * v - 1, 0, 1)
    g = 1 - np.abs(2 * v - 1)
    b = np.clip(1 - 2 * v, 0, 1)
    return (np.stack([r, g, b], axis=1) * 255).round().astype(np.uint8)


def project(camera: CameraSpec, points_world: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pixel coordinates (N, 2) of world points; NaN behind the camera."""
    p = transform_points(invert(camera.T_world_cam), points_world)
    K = camera.intrinsics.K
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p @ K.T)[:, :2] / p[:, 2:3]
    uv[p[:, 2] <= 1e-6] = np.nan
    return uv


def draw_grasp(
    image: NDArray[np.uint8], camera: CameraSpec, record: TrialRecord
) -> NDArray[np.uint8]:
    """Draw the chosen grasp (fingers, palm line, approach) and keypoints on ``image``."""
    import cv2

    img = np.ascontiguousarray(image[:, :, ::-1])  # RGB -> BGR for OpenCV
    if record.keypoints is not None:
        for uv in project(camera, record.keypoints.positions_world):
            if np.all(np.isfinite(uv)):
                cv2.circle(img, (int(uv[0]), int(uv[1])), 5, (0, 200, 0), -1)
    if record.best is not None:
        g = record.best.grasp
        T = g.T_world_gripper
        spec = record.gripper
        if spec is not None:
            # The hand's own collision surface at the grasp posture (every few points).
            pts = hand_points_world(spec, g.joint_positions, T)[::3]
            for u, v in project(camera, pts):
                if np.isfinite(u) and np.isfinite(v):
                    cv2.circle(img, (int(u), int(v)), 1, (0, 0, 255), -1)
        uv = project(camera, transform_points(T, np.array([[0, 0, 0.0], [0, 0, -0.12]])))
        if np.all(np.isfinite(uv)):
            cv2.line(
                img,
                tuple(int(x) for x in uv[0]),
                tuple(int(x) for x in uv[1]),
                (0, 0, 255),
                2,
                cv2.LINE_AA,
            )
        for c in project(camera, g.contacts_world):
            if np.all(np.isfinite(c)):
                cv2.circle(img, (int(c[0]), int(c[1])), 5, (255, 0, 255), -1)
    return img[:, :, ::-1]


def scene_picture(record: TrialRecord) -> NDArray[np.uint8] | None:
    """The overview before execution with the planned grasp, beside the scene after the hold."""
    import cv2

    if record.overview_before is None or record.overview_camera is None:
        return None
    left = draw_grasp(record.overview_before, record.overview_camera, record)
    panels = [left]
    if record.overview_after is not None:
        panels.append(np.asarray(record.overview_after))
    img = np.ascontiguousarray(np.concatenate(panels, axis=1)[:, :, ::-1])
    ex = record.execution
    text = f"{record.settings.object.name} / {record.settings.task} / {record.settings.sim.name}"
    if record.best is not None:
        text += f"  score {record.best.total:.2f}"
    if ex is not None:
        text += f"  {'STABLE' if ex.stable else 'NOT STABLE'} ({ex.reason})"
    elif record.status != "ok":
        text += f"  {record.status}"
    # A white band keeps the caption readable on any background (MuJoCo's sky is black).
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.7, 2)
    cv2.rectangle(img, (0, 0), (tw + 20, th + 20), (255, 255, 255), -1)
    cv2.putText(img, text, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2, cv2.LINE_AA)
    return img[:, :, ::-1]


def result_json(record: TrialRecord) -> str:
    """result.json's text: strict JSON (``allow_nan=False``), each NaN or infinity written as
    null and named under ``nonfinite_values``."""
    data, notes = clean_for_json(result_dict(record))
    if notes:
        log.warning("result.json: non-finite values written as null: %s", ", ".join(notes))
    data["nonfinite_values"] = notes
    return json.dumps(data, indent=2, allow_nan=False)


def write_png(path: Path, rgb: NDArray[np.uint8]) -> None:
    """An RGB image as PNG, through a temporary file and a rename."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
    if not ok:
        raise OSError(f"{path}: OpenCV could not encode a {rgb.shape} image as PNG")
    write_atomic(path, buf.tobytes())


@hookimpl
def taskgrasp_trial_finished(record: TrialRecord, run_dir: Path) -> None:
    """Write result.json first (it must survive a failing picture), then PLY and PNG."""
    write_atomic(run_dir / "result.json", result_json(record))
    out = record.settings.output
    if out.cloud_ply and record.cloud is not None and len(record.cloud):
        scores = point_scores(record)
        write_ply(
            run_dir / "cloud.ply",
            record.cloud.points_world,
            record.cloud.normals_world,
            colormap(scores),
            scores,
        )
    if out.scene_png:
        img = scene_picture(record)
        if img is not None:
            write_png(run_dir / "scene.png", img)
    if out.candidates_png:
        from taskgrasp_core.grasp_figure import write_candidates_png

        write_candidates_png(record, run_dir / "candidates.png")
    if out.views_png:
        for v in record.views:
            write_png(run_dir / f"{v.camera.name}_rgb.png", v.rgb)
