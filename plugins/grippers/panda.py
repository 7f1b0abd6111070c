"""The Franka Hand: a parallel jaw closed along its single eigengrasp against a point cloud."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.geometry import column_median, invert, make_pose, transform_points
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
    return c + _CORNER_SIGNS * h


_CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


def points_in_box(points: Float, box: Box, margin_m: float = 0.0) -> NDArray[np.bool_]:
    """Mask of ``points`` (N, 3), in the box's frame, inside ``box`` grown by ``margin_m``."""
    c = np.asarray(box.center)
    h = np.asarray(box.half_extents) + margin_m
    d = np.abs(points - c)
    # Three column tests, not np.all over the rows: the same mask, in a third of the time.
    return (d[:, 0] <= h[0]) & (d[:, 1] <= h[1]) & (d[:, 2] <= h[2])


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
        support_clearance_m: the height above the support plane the retreat aims for; 0 puts
            the fingertips on the support, as a robot pinching a flat object does under force
            control (the backend stops the descent on contact, see docs/objects.md).
        max_level_deg: ours, not the paper's: when the closing axis follows a tilted normal
            (the rim of a spoon's bowl, a thin wall's edge) and the lower finger would reach
            below the support even after the retreat, level the hand about the +y finger's
            face (the closing axis turned horizontal by at most this angle, the approach
            straight down) and close there: a hand pinching an object that lies flat stands
            its pads upright on the table. 0 disables.
        contact_inset_m: ours: None keeps contacts anywhere in the pad's footprint grown by
            ``collision_margin_m``; a number makes each finger stop at its pad's own face and
            requires its contact patch to reach this far inside the pad's edges, so a pad that
            would touch a thin object only with its tip or side edge (a spoon's handle under a
            tilted jaw) is no grasp.
        pad_length_m: ours: the length of the flat gripping pad at each fingertip (the
            Franka finger's inner face is flat only over its last 17.4 mm; above that it falls
            back by up to 2.5 mm toward the joint, panda_spec.py). A number requires each
            contact patch to lie on that pad (``contact_inset_m`` inside its upper edge too),
            so a jaw whose pads miss a thin wall and touch its top edge with the recessed
            part of a finger is no grasp. Checked where the hand ends up, after the retreat
            and levelling (which look for that place with the whole face). None: the whole
            inner face grips.
        below_support_tol_m: cloud points more than this below the support plane are ignored
            when closing: the object cannot be there, they are fusion artefacts (a TSDF
            leaves up to 10 mm of surface below the tray floor under a flat object). None
            keeps every point.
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
        max_level_deg: Annotated[float, Range(0.0, 90.0)] = 0.0,
        contact_inset_m: Annotated[float, Range(0.0, 0.008)] | None = None,
        pad_length_m: Annotated[float, Range(0.0, 0.06, low_open=True)] | None = None,
        below_support_tol_m: Annotated[float, Range(0.0, 0.1)] | None = None,
    ) -> None:
        self.spec = panda_gripper_spec(max_force_n)
        self.seed_point_tcp = np.array([0.0, MAX_WIDTH_M / 2.0, 0.0])
        self.contact_band_m = contact_band_m
        self.collision_margin_m = collision_margin_m
        self.max_backoff_m = max_backoff_m
        self.pregrasp_margin_m = pregrasp_margin_m
        self.max_retreat_m = max_retreat_m
        self.support_clearance_m = support_clearance_m
        self.max_level_rad = float(np.radians(max_level_deg))
        self.contact_inset_m = contact_inset_m
        self.pad_length_m = pad_length_m
        self.below_support_tol_m = below_support_tol_m
        self._columns_of: tuple[SurfaceCloud, Float] | None = None
        # Why the last close_on returned None ("no contact", "collision"); "" after a grasp.
        self.last_rejection = ""

    def close_on(
        self, cloud: SurfaceCloud, T_world_gripper: Float, support_z_m: float
    ) -> Grasp | None:
        """Close along the eigengrasp from fully open; None if it does not make two contacts
        (``last_rejection`` "no contact"), or the open hand collides with the cloud
        ("collision").

        ``T_world_gripper`` is the open hand's pose. If the +y finger would start inside the
        object, the open hand first backs off along +y (at most ``max_backoff_m``), as the
        arm does when it brings the open hand around an object. If the pre-shaped hand would
        then reach below ``support_z_m + support_clearance_m``, it retreats along its approach
        axis (at most ``max_retreat_m``) and closes again there; if that is not enough, it
        levels its closing axis (at most ``max_level_deg``) and retreats again.
        """
        T = np.asarray(T_world_gripper, dtype=np.float64)
        self.last_rejection = ""
        if self.below_support_tol_m is None:
            valid = np.ones(len(cloud), dtype=bool)
        else:
            valid = cloud.points_world[:, 2] >= support_z_m - self.below_support_tol_m
        grasp = self._close_retreating(cloud, T, support_z_m, valid)
        if grasp is not None and self.pad_length_m is not None:
            # Where the hand ends up (after any retreat or levelling) its pads must grip:
            # closed again from there with only the fingertip pads counting as contact.
            grasp = self._close(cloud, grasp.T_world_gripper, valid, pads_only=True)
        if grasp is not None:
            self.last_rejection = ""
        return grasp

    def _close_retreating(
        self, cloud: SurfaceCloud, T: Float, support_z_m: float, valid: NDArray[np.bool_]
    ) -> Grasp | None:
        grasp = self._close(cloud, T, valid)
        if grasp is None:
            return None
        floor = support_z_m + self.support_clearance_m
        if self.max_retreat_m <= 0 or self._lowest_z(grasp) >= floor:
            return grasp
        retreated = self._retreat(cloud, T, grasp, floor, valid)
        if self._lowest_z(retreated) >= floor or self.max_level_rad <= 0:
            return retreated
        T_level = self._levelled(T)
        if T_level is None:
            return retreated
        level = self._close(cloud, T_level, valid)
        if level is None:
            return retreated
        level = self._retreat(cloud, T_level, level, floor, valid)
        return level if self._lowest_z(level) >= floor else retreated

    def _retreat(
        self, cloud: SurfaceCloud, T: Float, grasp: Grasp, floor: float, valid: NDArray[np.bool_]
    ) -> Grasp:
        """``grasp`` closed again from ``T`` moved back along -z until the pre-shaped hand
        clears ``floor`` (at most ``max_retreat_m``); ``grasp`` itself if that fails."""
        lowest = self._lowest_z(grasp)
        rise_per_m = -grasp.T_world_gripper[2, 2]  # moving back along -z raises by -a_z
        if lowest >= floor or rise_per_m < 0.3:
            return grasp
        retreat = (floor - lowest) / rise_per_m + 1e-4
        if retreat > self.max_retreat_m:
            return grasp
        T_back = T @ make_pose(t=(0.0, 0.0, -retreat))
        return self._close(cloud, T_back, valid) or grasp

    def _levelled(self, T: Float) -> Float | None:
        """``T`` levelled about the open +y finger's face: the closing axis turned horizontal
        (about the hand's x axis, at most ``max_level_deg``) and the approach straight down,
        so the pads stand upright on the support; None beyond ``max_level_deg``.
        """
        y_z, z_z = T[2, 1], T[2, 2]
        if z_z > -1e-6:  # a horizontal or upward approach has no level pinch nearby
            return None
        # y' = cos(phi) y + sin(phi) z has no z part; with z_z < 0 the new approach
        # z' = cos(phi) z - sin(phi) y still points down.
        phi = float(np.arctan(-y_z / z_z))
        if abs(phi) > self.max_level_rad:
            return None
        half = MAX_WIDTH_M / 2.0
        y = np.cos(phi) * T[:3, 1] + np.sin(phi) * T[:3, 2]
        y[2] = 0.0
        y /= np.linalg.norm(y)
        z = np.array([0.0, 0.0, -1.0])  # then turned about y' until the approach is vertical
        face = T[:3, 3] + half * T[:3, 1]
        return make_pose(np.column_stack([np.cross(y, z), y, z]), face - half * y)

    def _reject(self, reason: str) -> None:
        """Record why a closing failed (``last_rejection``, read by the sampler)."""
        self.last_rejection = reason
        return None

    def _lowest_z(self, grasp: Grasp) -> float:
        """Lowest world z of the pre-shaped hand's boxes."""
        q = grasp.pregrasp_joint_positions
        opening = MAX_WIDTH_M if q is None else float(q[0] + q[1])
        corners = np.concatenate([box_corners(b) for b in gripper_boxes(opening)])
        return float(transform_points(grasp.T_world_gripper, corners)[:, 2].min())

    def _close(
        self, cloud: SurfaceCloud, T: Float, valid: NDArray[np.bool_], pads_only: bool = False
    ) -> Grasp | None:
        # Only points in the slab of the hand's boxes across x and along z can stop a finger
        # or collide: the rest of the cloud is dropped before the full transform. The kept
        # rows come out of the transform exactly as from the whole cloud's.
        keep = _in_slabs(self._columns(cloud), T, self._slabs())
        if len(keep) < 2:  # a lone row would take numpy's vector path; two points are no grasp
            return self._reject("no contact")
        points_world = cloud.points_world[keep]
        p = transform_points(invert(T), points_world)
        p[~valid[keep]] = np.inf  # outside every box and every footprint
        w_open = MAX_WIDTH_M
        pad = FINGER_PAD
        hx, hy, hz = pad.half_extents
        in_footprint = (np.abs(p[:, 0] - pad.center[0]) <= hx + self.collision_margin_m) & (
            np.abs(p[:, 2] - pad.center[2]) <= hz + self.collision_margin_m
        )
        shift = self._backoff(p[in_footprint, 1], w_open / 2.0, 2.0 * hy)
        if shift is None:  # the open +y finger would start inside the object
            return self._reject("collision")
        p[:, 1] -= shift
        T = T @ make_pose(t=(0.0, shift, 0.0))
        if self.contact_inset_m is None:
            on_pad = in_footprint
            inner = np.ones(len(p), dtype=bool)
        else:  # the pads stop at the first points of their own faces, not of the margin
            dx, dz = np.abs(p[:, 0] - pad.center[0]), np.abs(p[:, 2] - pad.center[2])
            on_pad = (dx <= hx) & (dz <= hz)
            inner = (dx <= hx - self.contact_inset_m) & (dz <= hz - self.contact_inset_m)
        if pads_only and self.pad_length_m is not None:  # only the pad at the fingertip grips
            tip_z = pad.center[2] + hz
            inner &= p[:, 2] >= tip_z - self.pad_length_m + (self.contact_inset_m or 0.0)
        between = on_pad & (np.abs(p[:, 1]) < w_open / 2.0)
        if np.count_nonzero(between) < 2:
            return self._reject("no contact")
        y = p[between, 1]
        y_max, y_min = float(y.max()), float(y.min())
        width = y_max - y_min
        if width < 2 * self.contact_band_m:  # both pads would stop on one patch of surface
            return self._reject("no contact")
        mid = 0.5 * (y_max + y_min)
        # Pre-shape: the hand approaches opened to the object's width plus a margin, so the
        # fingers need room only there (a fully open jaw tilted 12 degrees already reaches
        # 14 mm lower at its outer finger).
        pre_w = min(w_open, width + 2.0 * self.pregrasp_margin_m)
        p_centred = p - (0.0, mid, 0.0)
        for box in gripper_boxes(pre_w):
            if np.any(points_in_box(p_centred, box, self.collision_margin_m)):
                return self._reject("collision")
        idx = np.flatnonzero(between)
        plus = idx[y >= y_max - self.contact_band_m]
        minus = idx[y <= y_min + self.contact_band_m]
        # A finger that meets the object only with its edge or tip does not hold it.
        plus, minus = plus[inner[plus]], minus[inner[minus]]
        if len(plus) == 0 or len(minus) == 0:
            return self._reject("no contact")
        T_centered = T @ make_pose(t=(0.0, mid, 0.0))
        y_world = T[:3, 1]
        contacts = np.stack([points_world[plus].mean(axis=0), points_world[minus].mean(axis=0)])
        # Median, not mean: the patch of a pad on a face also catches edge points, whose
        # normals belong to the neighbouring faces.
        normals = np.stack(
            [
                _unit(column_median(cloud.normals_world[keep[plus]])),
                _unit(column_median(cloud.normals_world[keep[minus]])),
            ]
        )
        # The +y finger presses toward -y, the -y finger toward +y.
        directions = np.stack([-y_world, y_world])
        return panda_grasp(
            T_centered, width, contacts, normals, directions, pre_w, FINGER_LINKS, ("left", "right")
        )

    def _columns(self, cloud: SurfaceCloud) -> Float:
        """The cloud's points as three contiguous rows (3, N), kept for the last cloud: the
        slab test reads them for every candidate."""
        cached = self._columns_of
        if cached is None or cached[0] is not cloud:
            cached = self._columns_of = (cloud, np.ascontiguousarray(cloud.points_world.T))
        return cached[1]

    def _slabs(self) -> tuple[float, float, float]:
        """Half-width in x and the z range (TCP frame) of everything :meth:`_close` tests:
        the palm and finger boxes at any opening and the pads' footprint, grown by the
        margin (and 1 um, for the rounding of the slab test)."""
        m = self.collision_margin_m + 1e-6
        boxes = (PALM_BOX, *finger_boxes(MAX_WIDTH_M))
        x = max(abs(b.center[0]) + b.half_extents[0] for b in boxes) + m
        z_lo = min(b.center[2] - b.half_extents[2] for b in boxes) - m
        z_hi = max(b.center[2] + b.half_extents[2] for b in boxes) + m
        return x, z_lo, z_hi

    def _backoff(self, y: Float, face_m: float, thickness_m: float) -> float | None:
        """Smallest shift s in [0, max_backoff_m] that leaves no footprint point inside the +y
        finger's volume [face + s, face + s + thickness] (grown by the margin)."""
        m = self.collision_margin_m
        ys = np.sort(y)
        # Shift 0, then each shift that puts the finger's inner face just past a point, in
        # order; the first with no point inside the finger wins (all tested at once).
        shifts = ys - face_m + m + 1e-4
        shifts = np.concatenate([[0.0], shifts[(shifts > 0.0) & (shifts <= self.max_backoff_m)]])
        lo = np.searchsorted(ys, face_m + shifts - m, side="left")
        hi = np.searchsorted(ys, face_m + shifts + thickness_m + m, side="right")
        clear = np.flatnonzero(hi == lo)
        return float(shifts[clear[0]]) if len(clear) else None


def _in_slabs(columns: Float, T: Float, slabs: tuple[float, float, float]) -> NDArray[np.int64]:
    """Indices of the points ``columns`` (3, N) within ``|x| <= slabs[0]`` and ``slabs[1]
    <= z <= slabs[2]`` in the frame of pose ``T`` (two rows of the transform, not three)."""
    axes = np.ascontiguousarray(T[:3, [0, 2]].T)  # (2, 3): the frame's x and z in the world
    x, z = axes @ columns - (axes @ T[:3, 3])[:, None]
    x_max, z_lo, z_hi = slabs
    return np.flatnonzero((np.abs(x) <= x_max) & (z >= z_lo) & (z <= z_hi))


def _unit(v: Float) -> Float:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])


@hookimpl
def taskgrasp_register_grippers() -> dict[str, type]:
    """The Franka Hand, as ``gripper: {name: panda}``."""
    return {"panda": PandaGripper}
