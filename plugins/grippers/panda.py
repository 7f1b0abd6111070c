"""The Franka Hand: a parallel jaw closed along its single eigengrasp against a point cloud."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import invert, make_pose, transform_points
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import Box, Grasp, SurfaceCloud
from taskgrasp_core.validation import Range, checked
from taskgrasp_plugins.grippers.panda_spec import (
    FINGER_LINKS,
    FINGER_PAD,
    MAX_WIDTH_M,
    PALM_BOX,
    panda_grasp,
    panda_gripper_spec,
)

Float = NDArray[np.float64]


def box_corners(box: Box) -> Float:
    """(8, 3) corners of an axis-aligned box."""
    c = np.asarray(box.center)
    h = np.asarray(box.half_extents)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return c + signs * h


def points_in_box(points: Float, box: Box, margin_m: float = 0.0) -> NDArray[np.bool_]:
    """Mask of ``points`` (N, 3), in the box's frame, inside ``box`` grown by ``margin_m``."""
    c = np.asarray(box.center)
    h = np.asarray(box.half_extents) + margin_m
    return np.all(np.abs(points - c) <= h, axis=1)


def finger_boxes(opening_m: float) -> tuple[Box, Box]:
    """The two finger boxes in the TCP frame at an opening (distance between inner faces)."""
    pad = FINGER_PAD
    cx, cy, cz = pad.center
    plus = Box((cx, cy + opening_m / 2.0, cz), pad.half_extents)
    minus = Box((cx, -cy - opening_m / 2.0, cz), pad.half_extents)
    return plus, minus


def gripper_boxes(opening_m: float) -> tuple[Box, ...]:
    """Every collision box of the gripper (palm and both fingers) in the TCP frame."""
    return (PALM_BOX, *finger_boxes(opening_m))


class PandaGripper:
    """Closes the Panda's fingers symmetrically (the mimic joint is its one eigengrasp).

    Closing against a cloud: of the cloud points inside the pads' sweep (the pad's x-z
    footprint between the open fingers), the +y finger stops at the largest y and the -y
    finger at the smallest; the object is taken to slide so that both touch, and the TCP is
    re-centred between the contacts, as the arm's compliance does on the real robot.

    Args:
        max_force_n: grip force used by robot backends.
        contact_band_m: cloud points within this distance of a finger's stopping plane form
            its contact patch (mean position and normal).
        collision_margin_m: cloud points this close to the palm or the open fingers' outer
            volume count as a collision.
        max_backoff_m: how far the open hand may slide back along its closing axis to get
            the +y finger clear of the object before closing.
        pregrasp_margin_m: gap on each side between the pre-shaped fingers and the object
            during the approach.
        max_retreat_m: how far the hand may retreat along its approach axis to keep its
            fingertips above the support plane (0: never).
        support_clearance_m: the height above the support plane the retreat aims for.
    """

    @checked("gripper")
    def __init__(
        self,
        *,
        # The Franka Hand's continuous force is 70 N (140 N peak).
        max_force_n: Annotated[float, Range(0.0, 140.0, low_open=True)] = 70.0,
        contact_band_m: Annotated[float, Range(0.0, 0.02, low_open=True)] = 0.002,
        collision_margin_m: Annotated[float, Range(0.0, 0.02)] = 0.002,
        max_backoff_m: Annotated[float, Range(0.0, 0.1)] = 0.02,
        pregrasp_margin_m: Annotated[float, Range(0.0, 0.1)] = 0.01,
        max_retreat_m: Annotated[float, Range(0.0, 0.1)] = 0.012,
        support_clearance_m: Annotated[float, Range(0.0, 0.05)] = 0.004,
    ) -> None:
        self.spec = panda_gripper_spec(max_force_n)
        self.seed_point_tcp = np.array([0.0, MAX_WIDTH_M / 2.0, 0.0])
        self.contact_band_m = contact_band_m
        self.collision_margin_m = collision_margin_m
        self.max_backoff_m = max_backoff_m
        self.pregrasp_margin_m = pregrasp_margin_m
        self.max_retreat_m = max_retreat_m
        self.support_clearance_m = support_clearance_m

    def close_on(
        self, cloud: SurfaceCloud, T_world_gripper: Float, support_z_m: float
    ) -> Grasp | None:
        """Close along the eigengrasp from fully open; None if it does not make two contacts,
        or the open hand collides with the cloud.

        ``T_world_gripper`` is the open hand's pose. If the +y finger would start inside the
        object, the open hand first backs off along +y (at most ``max_backoff_m``), as the
        arm does when it brings the open hand around an object. If the pre-shaped hand would
        then reach below ``support_z_m + support_clearance_m``, it retreats along its approach
        axis (at most ``max_retreat_m``) and closes again there.
        """
        grasp = self._close(cloud, np.asarray(T_world_gripper, dtype=np.float64))
        if grasp is None or self.max_retreat_m <= 0:
            return grasp
        lowest = self._lowest_z(grasp)
        floor = support_z_m + self.support_clearance_m
        rise_per_m = -grasp.T_world_gripper[2, 2]  # moving back along -z raises by -a_z
        if lowest >= floor or rise_per_m < 0.3:
            return grasp
        retreat = (floor - lowest) / rise_per_m + 1e-4
        if retreat > self.max_retreat_m:
            return grasp
        T_back = np.asarray(T_world_gripper, dtype=np.float64) @ make_pose(t=(0.0, 0.0, -retreat))
        return self._close(cloud, T_back) or grasp

    def _lowest_z(self, grasp: Grasp) -> float:
        """Lowest world z of the pre-shaped hand's boxes."""
        q = grasp.pregrasp_joint_positions
        opening = MAX_WIDTH_M if q is None else float(q[0] + q[1])
        corners = np.concatenate([box_corners(b) for b in gripper_boxes(opening)])
        return float(transform_points(grasp.T_world_gripper, corners)[:, 2].min())

    def _close(self, cloud: SurfaceCloud, T: Float) -> Grasp | None:
        p = transform_points(invert(T), cloud.points_world)
        w_open = MAX_WIDTH_M
        pad = FINGER_PAD
        hx, hy, hz = pad.half_extents
        in_footprint = (np.abs(p[:, 0] - pad.center[0]) <= hx + self.collision_margin_m) & (
            np.abs(p[:, 2] - pad.center[2]) <= hz + self.collision_margin_m
        )
        shift = self._backoff(p[in_footprint, 1], w_open / 2.0, 2.0 * hy)
        if shift is None:
            return None
        p[:, 1] -= shift
        T = T @ make_pose(t=(0.0, shift, 0.0))
        between = in_footprint & (np.abs(p[:, 1]) < w_open / 2.0)
        if np.count_nonzero(between) < 2:
            return None
        y = p[between, 1]
        y_max, y_min = float(y.max()), float(y.min())
        width = y_max - y_min
        if width < 2 * self.contact_band_m:
            return None
        mid = 0.5 * (y_max + y_min)
        # Pre-shape: the hand approaches opened to the object's width plus a margin, so the
        # fingers need room only there (a fully open jaw tilted 12 degrees already reaches
        # 14 mm lower at its outer finger).
        pre_w = min(w_open, width + 2.0 * self.pregrasp_margin_m)
        p_centred = p - (0.0, mid, 0.0)
        for box in gripper_boxes(pre_w):
            if np.any(points_in_box(p_centred, box, self.collision_margin_m)):
                return None
        idx = np.flatnonzero(between)
        plus = idx[y >= y_max - self.contact_band_m]
        minus = idx[y <= y_min + self.contact_band_m]
        T_centered = T @ make_pose(t=(0.0, mid, 0.0))
        y_world = T[:3, 1]
        contacts = np.stack(
            [cloud.points_world[plus].mean(axis=0), cloud.points_world[minus].mean(axis=0)]
        )
        # Median, not mean: the patch of a pad on a face also catches edge points, whose
        # normals belong to the neighbouring faces.
        normals = np.stack(
            [
                _unit(np.median(cloud.normals_world[plus], axis=0)),
                _unit(np.median(cloud.normals_world[minus], axis=0)),
            ]
        )
        # The +y finger presses toward -y, the -y finger toward +y.
        directions = np.stack([-y_world, y_world])
        grasp = panda_grasp(T_centered, width, contacts, normals, directions, pre_w)
        return replace(grasp, contact_links=FINGER_LINKS, contact_fingers=("left", "right"))

    def _backoff(self, y: Float, face_m: float, thickness_m: float) -> float | None:
        """Smallest shift s in [0, max_backoff_m] that leaves no footprint point inside the +y
        finger's volume [face + s, face + s + thickness] (grown by the margin)."""
        m = self.collision_margin_m
        ys = np.sort(y)

        def clear(s: float) -> bool:
            lo = np.searchsorted(ys, face_m + s - m, side="left")
            hi = np.searchsorted(ys, face_m + s + thickness_m + m, side="right")
            return bool(hi == lo)

        if clear(0.0):
            return 0.0
        for s in ys - face_m + m + 1e-4:
            if 0.0 < s <= self.max_backoff_m and clear(float(s)):
                return float(s)
        return None


def _unit(v: Float) -> Float:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])


@hookimpl
def taskgrasp_register_grippers() -> dict[str, type]:
    """The Franka Hand, as ``gripper: {name: panda}``."""
    return {"panda": PandaGripper}
