"""The trial's scene, engine-agnostic: table and tray geometry and colours, object placement.

Both engines build the environment from :func:`environment_boxes`, so the table and the tray
have the same collision boxes and the same colours in MuJoCo and in PyBullet (a learned
detector trained on one engine's pictures sees the same scene in the other). Nothing here
imports a physics engine.

Geometry, written down once (all from :class:`~taskgrasp_core.types.SceneLayout`):

* the table is a ``TABLE_THICKNESS_M`` slab whose top is at ``table_top_z_m``;
* the tray floor's top is the support (``support_z_m = table_top_z_m + tray_floor_height_m``);
  its box reaches down into the table, at least ``TRAY_FLOOR_MIN_THICKNESS_M`` thick, so deep
  penetration is resolved upwards (an object rammed 5 mm into a 1 cm slab was pushed out
  through its bottom, the shorter way out, and fell through the table);
* ``tray_wall_height_m`` is the tray's total height above the table: the walls stand on the
  table inside the tray's footprint, those at +-x spanning the full width, those at +-y fitting
  between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import UnreachableError
from taskgrasp_core.geometry import transform_points
from taskgrasp_core.types import Keypoints3D, ObjectModel, SceneLayout, SceneSpec

Float = NDArray[np.float64]

TABLE_THICKNESS_M = 0.05
TRAY_FLOOR_MIN_THICKNESS_M = TABLE_THICKNESS_M + 0.01
TABLE_RGBA: tuple[float, float, float, float] = (0.62, 0.50, 0.38, 1.0)
TRAY_RGBA: tuple[float, float, float, float] = (0.55, 0.55, 0.57, 1.0)


@dataclass(frozen=True)
class Box:
    """One static box of the environment: world-aligned, centre and half extents in metres."""

    name: str
    center_world_m: tuple[float, float, float]
    half_extents_m: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def environment_boxes(layout: SceneLayout) -> tuple[Box, ...]:
    """Table, tray floor and the four tray walls (see the module docstring for the geometry)."""
    z0 = layout.table_top_z_m
    tx, ty = layout.table_center_xy_m
    sx, sy = layout.table_size_m
    cx, cy = layout.tray_center_xy_m
    lx, ly = layout.tray_size_m
    t = layout.tray_wall_thickness_m
    hf = layout.tray_floor_height_m
    hw = max(layout.tray_wall_height_m, hf)
    hb = max(hf, TRAY_FLOOR_MIN_THICKNESS_M)
    boxes = [
        Box(
            "table",
            (tx, ty, z0 - TABLE_THICKNESS_M / 2),
            (sx / 2, sy / 2, TABLE_THICKNESS_M / 2),
            TABLE_RGBA,
        ),
        Box("tray_floor", (cx, cy, z0 + hf - hb / 2), (lx / 2, ly / 2, hb / 2), TRAY_RGBA),
    ]
    walls = {
        "tray_wall_xp": ((cx + lx / 2 - t / 2, cy), (t / 2, ly / 2)),
        "tray_wall_xn": ((cx - lx / 2 + t / 2, cy), (t / 2, ly / 2)),
        "tray_wall_yp": ((cx, cy + ly / 2 - t / 2), (lx / 2 - t, t / 2)),
        "tray_wall_yn": ((cx, cy - ly / 2 + t / 2), (lx / 2 - t, t / 2)),
    }
    for name, ((wx, wy), (hx, hy)) in walls.items():
        boxes.append(Box(name, (wx, wy, z0 + hw / 2), (hx, hy, hw / 2), TRAY_RGBA))
    return tuple(boxes)


def check_object_placement(scene: SceneSpec, max_reach_m: float, max_penetration_m: float) -> None:
    """Reject an object pose out of the arm's reach or sunk into the support.

    The centre of mass must lie within ``max_reach_m`` of the base axis, and the lowest hull
    vertex at most ``max_penetration_m`` below the surface under it (the tray floor inside the
    tray's footprint, the table top elsewhere). Raises :class:`UnreachableError`, naming the
    config key of the limit.
    """
    obj, T = scene.object, scene.T_world_obj
    com = transform_points(T, obj.com_obj[None])[0]
    r_m = float(np.hypot(com[0], com[1]))
    if r_m > max_reach_m:
        raise UnreachableError(
            f"object centre of mass is {r_m:.3f} m from the Panda's base axis; the backend "
            f"accepts at most sim.max_reach_m = {max_reach_m:.3f} m"
        )
    pts = transform_points(T, np.vstack(obj.collision_hulls))
    low = pts[int(np.argmin(pts[:, 2]))]
    surface = surface_below(scene.layout, float(low[0]), float(low[1]))
    depth_m = surface - float(low[2])
    if depth_m > max_penetration_m:
        raise UnreachableError(
            f"object's lowest collision vertex is {depth_m * 1000:.1f} mm below the surface "
            f"under it (z = {surface:.3f} m); at most sim.max_penetration_m = "
            f"{max_penetration_m * 1000:.1f} mm is accepted"
        )


def surface_below(layout: SceneLayout, x_m: float, y_m: float) -> float:
    """Height of the support under (x, y): the tray floor inside the tray, else the table."""
    cx, cy = layout.tray_center_xy_m
    lx, ly = layout.tray_size_m
    if abs(x_m - cx) <= lx / 2 and abs(y_m - cy) <= ly / 2:
        return layout.support_z_m
    return layout.table_top_z_m


def keypoints_at(obj: ObjectModel, T_world_obj: Float) -> Keypoints3D:
    """Ground-truth keypoints of ``obj`` placed at ``T_world_obj`` (confidence 1)."""
    return Keypoints3D(
        names=tuple(obj.keypoint_names),
        positions_world=transform_points(T_world_obj, obj.keypoints_obj),
        links=tuple((int(a), int(b)) for a, b in obj.keypoint_links),
        confidence=np.ones(len(obj.keypoint_names)),
    )
