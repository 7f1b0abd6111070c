"""Observer: what a robot program needs to execute the planned grasp, and the capture writer.

``grasp.json`` (schema in docs/capture.md) gives the grasp as TCP and hand (flange) poses in
the world frame and, when the source knows the robot base, in the base frame; the pre-grasp
poses ``execution.pregrasp_offset_m`` back along the approach axis (as the simulators execute
it); the hand's eigengrasp amplitudes and joints at the grasp and in the pre-shape; the score
breakdown; the depth faults and where
the masks came from. ``grasp_on_cloud.png`` draws the grasp on the fused cloud from two virtual
cameras. With ``output.capture=true`` the trial's views are written as a capture
(:func:`taskgrasp_core.capture.write_capture`) into ``capture/``.

Registered through the entry-point group (``observers_plan``) like every other plugin.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert, look_at, make_pose, transform_points
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.outputs import colormap, draw_grasp, point_scores, project
from taskgrasp_core.records import TrialRecord
from taskgrasp_core.types import CameraIntrinsics, CameraSpec

GRASP_SCHEMA_VERSION = 1

FRAMES = {
    "world": "the observation's world frame (z up, normal to the support plane)",
    "base": "the robot base (capture field T_world_base); poses T_base_* only when it is known",
    "gripper": "the TCP between the finger pads: z along the approach (palm to fingertips), "
    "y the closing axis, x = y cross z",
    "hand": "the flange-mounted hand frame (panda_hand for the Panda): T_hand_gripper = "
    "T_hand_tcp of the gripper spec",
}


def _m(a: Any) -> Any:
    return None if a is None else np.asarray(a, dtype=np.float64).round(7).tolist()


def plan_dict(record: TrialRecord) -> dict[str, Any] | None:
    """The content of grasp.json (None without a planned grasp)."""
    if record.best is None or record.observation is None:
        return None
    s = record.settings
    obs = record.observation
    g = record.best.grasp
    spec = record.gripper_spec
    T_hand_tcp = np.eye(4) if spec is None else spec.T_hand_tcp
    offset = s.protocol.pregrasp_offset_m
    T_world_gripper = g.T_world_gripper
    # Pre-grasp: back along the approach axis (gripper z), as the simulators execute it.
    T_world_pre = T_world_gripper @ make_pose(None, (0.0, 0.0, -offset))
    poses = {
        "T_world_gripper": T_world_gripper,
        "T_world_hand": T_world_gripper @ invert(T_hand_tcp),
        "T_world_gripper_pregrasp": T_world_pre,
        "T_world_hand_pregrasp": T_world_pre @ invert(T_hand_tcp),
    }
    out: dict[str, Any] = {
        "schema_version": GRASP_SCHEMA_VERSION,
        "status": record.status,
        "source": obs.source,
        "executor": s.executor,
        "object_class": obs.schema.class_name,
        "task": s.task,
        "gripper": None if spec is None else spec.name,
        "frames": FRAMES,
        **{k: _m(v) for k, v in poses.items()},
        "T_world_base": _m(obs.T_world_base),
    }
    if obs.T_world_base is not None:
        T_base_world = invert(obs.T_world_base)
        for k, v in poses.items():
            out[k.replace("T_world_", "T_base_")] = _m(T_base_world @ v)
    out["pregrasp_offset_m"] = offset
    # The hand's posture: eigengrasp amplitudes a and joints q (q = origin + a E, with the
    # fingers that stopped early kept where they touched), at the grasp and in the pre-shape.
    pre_a = g.pregrasp_amplitudes
    if pre_a is None and spec is not None:
        pre_a = spec.open_amplitudes()
    pre_q = g.pregrasp_joint_positions
    if pre_q is None and spec is not None and pre_a is not None:
        pre_q = spec.posture(pre_a)
    out["hand"] = {
        "eigengrasp_names": None if spec is None else list(spec.eigengrasp_names),
        "joint_names": None if spec is None else list(spec.joint_names),
        "amplitudes": _m(g.amplitudes),
        "joint_positions": _m(g.joint_positions),
        "pregrasp_amplitudes": _m(pre_a),
        "pregrasp_joint_positions": _m(pre_q),
        "eigengrasp_origin": None if spec is None else _m(spec.eigengrasp_origin),
        "eigengrasps": None if spec is None else _m(spec.eigengrasps),
    }
    out["contact_fingers"] = list(g.contact_fingers)
    out["contacts_world"] = _m(g.contacts_world)
    out["contact_normals_world"] = _m(g.contact_normals_world)
    terms = {record.criterion_symbols.get(k, k): v for k, v in record.best.terms.items()}
    out["score"] = {**terms, "total": record.best.total, "by_criterion": dict(record.best.terms)}
    out["cloud"] = {
        "file": "cloud.ply",
        "points": 0 if record.cloud is None else len(record.cloud),
    }
    out["masks_from"] = obs.masks_from
    out["depth_faults"] = {k: dict(v) for k, v in obs.depth_faults.items()}
    out["realism"] = dict(record.realism)
    return out


def _virtual_camera(
    target: NDArray[np.float64],
    azimuth_rad: float,
    elevation_rad: float,
    distance_m: float,
    name: str,
) -> CameraSpec:
    eye = target + distance_m * np.array(
        [
            math.cos(elevation_rad) * math.cos(azimuth_rad),
            math.cos(elevation_rad) * math.sin(azimuth_rad),
            math.sin(elevation_rad),
        ]
    )
    up = (1.0, 0.0, 0.0) if elevation_rad > math.radians(85) else (0.0, 0.0, 1.0)
    intr = CameraIntrinsics.from_hfov(640, 480, math.radians(45.0))
    return CameraSpec(name, intr, look_at(eye, target, up))


def splat(
    camera: CameraSpec, points: NDArray[np.float64], colours: NDArray[np.uint8], radius_px: int = 3
) -> NDArray[np.uint8]:
    """A white image with the points drawn as discs, far to near (a painter's z-buffer)."""
    import cv2

    intr = camera.intrinsics
    img = np.full((intr.height_px, intr.width_px, 3), 255, np.uint8)
    p_cam = transform_points(invert(camera.T_world_cam), points)
    uv = project(camera, points)
    order = np.argsort(-p_cam[:, 2])
    for i in order:
        if not np.all(np.isfinite(uv[i])):
            continue
        c = tuple(int(x) for x in colours[i][::-1])  # RGB -> BGR
        cv2.circle(img, (int(uv[i, 0]), int(uv[i, 1])), radius_px, c, -1, cv2.LINE_AA)
    return img[:, :, ::-1]


def grasp_on_cloud(record: TrialRecord) -> NDArray[np.uint8] | None:
    """Two panels, oblique and top-down: the cloud coloured by candidate score (blue 0 to red
    1), the grasp (red fingers, palm and approach), its contacts (magenta), keypoints (green)."""
    import cv2

    if record.cloud is None or len(record.cloud) == 0:
        return None
    pts = record.cloud.points_world
    target = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    distance = max(0.25, 1.6 * extent)
    az = 0.0
    if record.best is not None:  # look across the closing axis, so both fingers show
        y = record.best.grasp.T_world_gripper[:3, 1]
        az = math.atan2(y[1], y[0]) + math.pi / 2
    cams = [
        _virtual_camera(target, az, math.radians(40.0), distance, "oblique"),
        _virtual_camera(target, az, math.radians(89.0), distance, "top"),
    ]
    colours = colormap(point_scores(record))
    panels = [draw_grasp(splat(c, pts, colours), c, record) for c in cams]
    img = np.ascontiguousarray(np.concatenate(panels, axis=1)[:, :, ::-1])
    obs = record.observation
    text = f"{obs.schema.class_name if obs else '?'} / {record.settings.task}"
    if record.best is not None:
        text += f"  score {record.best.total:.2f}"
    else:
        text += f"  {record.status}"
    cv2.putText(img, text, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2, cv2.LINE_AA)
    return img[:, :, ::-1]


def _write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False))
    os.replace(tmp, path)


@hookimpl
def taskgrasp_trial_finished(record: TrialRecord, run_dir: Path) -> None:
    """Write grasp.json and grasp_on_cloud.png (``output.plan``) and the capture
    (``output.capture``)."""
    import cv2

    from taskgrasp_core.capture import write_capture

    out = record.settings.output
    if out.plan:
        plan = plan_dict(record)
        if plan is not None:
            _write_json_atomic(run_dir / "grasp.json", plan)
        img = grasp_on_cloud(record)
        if img is not None:
            cv2.imwrite(str(run_dir / "grasp_on_cloud.png"), img[:, :, ::-1])
    obs = record.observation
    if out.capture and obs is not None:
        write_capture(
            run_dir / "capture",
            obs.views,
            obs.schema.class_name,
            obs.support_z_m,
            T_world_base=obs.T_world_base,
            keypoints_truth=obs.keypoints_truth,
        )
