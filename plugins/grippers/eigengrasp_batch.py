"""The eigengrasp closing of :mod:`eigengrasp` for many candidate poses at once (issue 10, item 2).

:meth:`EigengraspHand.close_on` is the readable reference: one pose, one spread, one finger
after the other. :class:`BatchClosing` runs the same algorithm (same pre-shapes, coarse steps,
bisection, contacts and rejection reasons) on every candidate x spread of a sampler round
together, and gives the same grasps (``tests/plugins/test_eigengrasp_batch.py`` compares
them). It is fast because it tests far fewer link points, not because numpy is faster:

- the postures of the pre-shapes and coarse steps are the same for every candidate, so their
  forward kinematics is computed once per hand;
- a link's surface points are grouped into chunks of about a centimetre; a chunk whose centre
  is farther from the cloud than its radius plus the band (one lookup in a coarse grid,
  :class:`NearGrid`) cannot touch, and its points are not looked up;
- the coarse pass goes step by step and stops testing a finger at its first touching step
  (the reference tests all steps and keeps the first);
- the palm, which the closing does not move, is tested once per candidate.

Shapes: C candidates, S spreads, K = C x S closings, F fingers, D joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter
from scipy.spatial import cKDTree

from taskgrasp_core.geometry import column_median, invert, transform_points
from taskgrasp_core.hands import link_poses
from taskgrasp_core.types import Grasp, SurfaceCloud
from taskgrasp_plugins.grippers.eigengrasp import (
    REASONS,
    grid_lookup,
    hull_lowest_z,
    levelled,
    retreat_m,
    retreated,
    sweep_lowest_z,
)

if TYPE_CHECKING:
    from taskgrasp_plugins.grippers.eigengrasp import BandGrid, EigengraspHand

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Bool = NDArray[np.bool_]

CHUNK_M = 0.012  # edge of the link-frame cells that group a link's points into chunks
NEAR_VOXEL_M = 0.004  # voxel of the coarse grid of :class:`NearGrid` for chunks
LINK_VOXEL_M = 0.008  # and for whole links
# Closings x coarse steps the coarse pass tests per call, at most (:meth:`BatchClosing._close`).
STEP_BATCH = 1024
# What a closing of :meth:`BatchClosing._all_attempts` is: at its pose, retreated, levelled.
_POSE, _RETREAT, _LEVEL = 0, 1, 2


def _apply(T: Float, points: Float) -> Float:
    """``points`` (M, 3) moved by each of the poses ``T`` (n, 4, 4): (n, M, 3), as one
    matrix product (a batched 3 x 3 product per point is several times slower)."""
    n = len(T)
    R = T[:, :3, :3].transpose(2, 0, 1).reshape(3, 3 * n)  # columns: R_n^T stacked
    return (points @ R).reshape(len(points), n, 3).transpose(1, 0, 2) + T[:, None, :3, 3]


def _apply_mn(T: Float, points: Float) -> Float:
    """The rotations of :func:`_apply` only, laid out (M, n, 3): gathering a few of the
    products from this layout avoids copying all of them."""
    n = len(T)
    R = T[:, :3, :3].transpose(2, 0, 1).reshape(3, 3 * n)
    return (points @ R).reshape(len(points), n, 3)


@dataclass(frozen=True)
class LinkChunks:
    """A link's planning points grouped into chunks (link frame).

    Attributes:
        points: (M, 3) the link's points, sorted by chunk.
        chunk_of: (M,) chunk index of each point.
        centres: (Q, 3) chunk centres (the mean of their points).
        radii: (Q,) largest distance of a chunk's point from its centre.
        order: (M,) index of each point in the link's own order.
    """

    points: Float
    chunk_of: Int
    centres: Float
    radii: Float
    order: Int

    @classmethod
    def of(cls, points: Float, cell_m: float = CHUNK_M) -> LinkChunks:
        """Chunks of ``points`` (M, 3): one per occupied cell of edge ``cell_m``."""
        keys = np.floor(points / cell_m).astype(np.int64)
        _, chunk_of = np.unique(keys, axis=0, return_inverse=True)
        chunk_of = chunk_of.reshape(-1)
        order = np.argsort(chunk_of, kind="stable")
        points, chunk_of = points[order], chunk_of[order]
        n = int(chunk_of.max()) + 1 if len(chunk_of) else 0
        counts = np.bincount(chunk_of, minlength=n)
        centres = (
            np.stack(
                [np.bincount(chunk_of, weights=points[:, i], minlength=n) for i in range(3)], axis=1
            )
            / np.maximum(counts, 1)[:, None]
        )
        d = np.linalg.norm(points - centres[chunk_of], axis=1)
        radii = np.zeros(n)
        np.maximum.at(radii, chunk_of, d)
        return cls(points, chunk_of.astype(np.int64), centres, radii, order.astype(np.int64))


class NearGrid:
    """Coarse voxels within ``reach_m`` (or a little more) of a cloud: a chunk whose centre
    lies outside them has no point within ``reach_m - radius`` of the cloud.

    Built by a box dilation of the occupied coarse voxels (three 1-D maximum filters), so it
    errs toward "near" (corners of the box reach sqrt(3) further), never toward "far".

    Args:
        points_world: (N, 3) cloud points.
        reach_m: the distance a chunk centre must be within to count as near.
        voxel_m: coarse voxel edge.
    """

    def __init__(self, points_world: Float, reach_m: float, voxel_m: float = NEAR_VOXEL_M):
        self.voxel_m = voxel_m
        # |c - p| <= reach on each axis puts their voxels at most floor(reach / h) + 1 apart.
        k = int(np.floor(reach_m / voxel_m)) + 1
        self.origin = points_world.min(axis=0) - (k + 1) * voxel_m
        idx = np.floor((points_world - self.origin) / voxel_m).astype(np.int64)
        shape = idx.max(axis=0) + k + 2
        occ = np.zeros(tuple(int(v) for v in shape), dtype=bool)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        self.mask = maximum_filter(occ, size=2 * k + 1, mode="constant", cval=False)
        self._padded = np.pad(self.mask, 1)

    def near(self, points_world: Float) -> Bool:
        """Mask of ``points_world`` (..., 3) in a near voxel (outside the grid: far)."""
        return grid_lookup(self._padded, self.origin, self.voxel_m, points_world)


@dataclass
class _CloudData:
    cloud: SurfaceCloud
    band: BandGrid
    near: NearGrid  # chunk centres
    near_link: NearGrid  # link centres
    tree: cKDTree


@dataclass
class _Closings:
    """What the batched closing knows about n closings once every finger has stopped."""

    T_wh: Float  # (n, 4, 4) hand poses
    T_final: Float  # (n, L, 4, 4) world link poses at the final posture
    poses_final: Float  # (n, L, 4, 4) the same in the hand frame
    poses_press: Float  # (n, L, 4, 4) hand frame, pressed a little further
    nearest: Int  # (n, F) index of each finger's nearest link (-1: none)
    holds: Bool  # (n, F) the finger touches with one of its contact links
    stop: Float  # (n, F) closing amplitude where each finger stopped
    touching: Bool  # (n, F) the finger touched something
    a0: Float  # (n, E) the pre-shape's amplitudes
    q_final: Float  # (n, D)
    q_start: Float  # (n, D) the pre-shape's posture
    low: Bool  # (n,) the closed hand reaches below the support
    retreat: Float  # (n,) retreat along the approach a finger on the support asks for (m)


@dataclass
class _Attempt:
    """One pass of closings: per closing a reason or (key, index into ``closings``,
    contacts), the closings that got past their pre-shape, the retreat each asks for (m, 0:
    none), and whether its pre-shapes went through the support."""

    results: list[str | tuple[tuple[int, float], int, list]]
    closings: _Closings | None
    retreat: Float
    blocked: Bool


class BatchClosing:
    """:meth:`EigengraspHand.close_on` for many poses: :meth:`close_many`.

    Args:
        hand: the hand whose settings and geometry it uses.
    """

    def __init__(self, hand: EigengraspHand) -> None:
        self.hand = hand
        spec = hand.spec
        self.spec = spec
        self.links = list(hand.geometry)  # every link with geometry, in a fixed order
        self.link_index = {name: i for i, name in enumerate(self.links)}
        self.chunks = {name: LinkChunks.of(hand.geometry[name].points) for name in self.links}
        r_max = max(float(c.radii.max()) for c in self.chunks.values() if len(c.radii))
        self.max_chunk_radius = r_max
        # A sphere around each link's points: a link far from the cloud skips its chunks.
        self.link_centre = {}
        r_link = 0.0
        for name, ch in self.chunks.items():
            if len(ch.points):
                c = 0.5 * (ch.points.min(axis=0) + ch.points.max(axis=0))
                self.link_centre[name] = c
                r_link = max(r_link, float(np.linalg.norm(ch.points - c, axis=1).max()))
        self.max_link_radius = r_link
        # The support hulls' bounding spheres (centre, radius) in the link frame.
        self.hull_sphere = {}
        for name, hv in hand.support_hulls.items():
            c = 0.5 * (hv.min(axis=0) + hv.max(axis=0))
            self.hull_sphere[name] = (c, float(np.linalg.norm(hv - c, axis=1).max()))
        self.fingers = spec.fingers
        self.finger_links = [
            [link for link in f.links if link in self.link_index] for f in self.fingers
        ]
        self.moving = hand._moving
        self.finger_ids = [[self.link_index[x] for x in fl] for fl in self.finger_links]
        self.contact_ids = [
            [self.link_index[x] for x in f.contact_links if x in self.link_index]
            for f in self.fingers
        ]
        self.spreads = np.array(hand._spreads())  # (S, E)
        ci = spec.close_eigengrasp
        self.ci = ci
        self.lo, self.hi = (float(v) for v in spec.amplitude_range[ci])
        self.pre = np.array(
            [self.lo + f * (self.hi - self.lo) for f in hand.preshape_values]
        )  # (P,) closing amplitudes of the pre-shapes
        # The postures every candidate shares: each spread x pre-shape, and its coarse steps.
        n_s, n_p, n_steps = len(self.spreads), len(self.pre), hand.close_steps
        a = np.repeat(self.spreads[:, None, None, :], n_p, axis=1)
        a = np.repeat(a, n_steps, axis=2).copy()  # (S, P, T, E)
        self.steps = np.stack([np.linspace(p, self.hi, n_steps) for p in self.pre])  # (P, T)
        a[..., ci] = self.steps[None]
        a0 = a[:, :, 0].copy()
        a0[..., ci] = self.pre[None]
        self.a0 = a0  # (S, P, E)
        self.q0 = spec.posture(a0)  # (S, P, D)
        q_steps = spec.posture(a.reshape(-1, a.shape[-1]))
        self.step_poses = self._stack(link_poses(spec, q_steps), (n_s, n_p, n_steps))
        self.pre_poses = self._stack(
            link_poses(spec, self.q0.reshape(-1, len(spec.joints))), (n_s, n_p)
        )
        self._data: _CloudData | None = None
        self.T_tcp_hand = invert(spec.T_hand_tcp)

    def _stack(self, poses: dict[str, Float], shape: tuple[int, ...]) -> Float:
        """``{link: (B, 4, 4)}`` as one array (*shape, L, 4, 4) in ``self.links`` order."""
        out = np.stack([poses[name] for name in self.links], axis=1)
        return out.reshape(*shape, len(self.links), 4, 4)

    # -- per cloud ---------------------------------------------------------------------------

    def cloud_data(self, cloud: SurfaceCloud) -> _CloudData:
        """Band grid, near grid and KD-tree of ``cloud`` (built once per cloud)."""
        hand = self.hand
        if self._data is None or self._data.cloud is not cloud:
            if hand._grid is None or hand._grid[0] is not cloud:
                from taskgrasp_plugins.grippers.eigengrasp import BandGrid

                hand._grid = (cloud, BandGrid(cloud.points_world, hand.contact_band_m))
            band = hand._grid[1]
            # The farthest a point the band grid flags (or a contact query reaches) can lie
            # from its cloud point: the dilation radius plus a voxel diagonal.
            r = int(np.ceil(hand.contact_band_m / band.voxel_m))
            slack = max((r + np.sqrt(3.0)) * band.voxel_m, 1.5 * hand.contact_band_m)
            near = NearGrid(cloud.points_world, self.max_chunk_radius + slack + 1e-6)
            near_link = NearGrid(
                cloud.points_world, self.max_link_radius + slack + 1e-6, LINK_VOXEL_M
            )
            self._data = _CloudData(cloud, band, near, near_link, cKDTree(cloud.points_world))
        return self._data

    # -- the primitive: link points in the band ----------------------------------------------

    def link_hits(self, link: str, T_world_link: Float) -> Int:
        """How many of ``link``'s points lie in the cloud's band, for each of the poses
        ``T_world_link`` (n, 4, 4); the same counts as looking every point up."""
        assert self._data is not None
        n = len(T_world_link)
        ch = self.chunks[link]
        if n == 0 or len(ch.points) == 0:
            return np.zeros(n, dtype=np.int64)
        out = np.zeros(n, dtype=np.int64)
        c = T_world_link[:, :3, :3] @ self.link_centre[link] + T_world_link[:, :3, 3]
        rows = np.flatnonzero(self._data.near_link.near(c))
        if len(rows) == 0:
            return out
        T_world_link = T_world_link[rows]
        centres = _apply(T_world_link, ch.centres)  # (r, Q, 3)
        near = self._data.near.near(centres)  # (r, Q)
        jj, mm = np.nonzero(near[:, ch.chunk_of])
        if len(jj) == 0:
            return out
        # Every point in one matrix product, then only the near ones looked up.
        p = _apply_mn(T_world_link, ch.points)[mm, jj] + T_world_link[jj, :3, 3]
        hit = self._data.band.touches(p)
        out[rows] = np.bincount(jj[hit], minlength=len(rows))
        return out

    # -- closing -----------------------------------------------------------------------------

    def close_many(
        self,
        cloud: SurfaceCloud,
        T_world_gripper: Float,
        support_z_m: float,
        like: Grasp | None = None,
    ) -> tuple[list[Grasp | None], list[str]]:
        """Close from the pre-shape at each of ``T_world_gripper`` (C, 4, 4): per pose the
        grasp or None, and the reason ("" for a grasp), as ``close_on`` gives them.

        Every candidate x spread closes at its pose and is followed up as ``close_on`` does
        (:meth:`_all_attempts`: retreated, levelled); per candidate the best of all its
        closings wins, in the reference's order (spread by spread, the pose first). With
        ``like``, only the spread of that grasp (:meth:`EigengraspHand.spreads_like`)."""
        Tg = np.asarray(T_world_gripper, dtype=np.float64).reshape(-1, 4, 4)
        spread_ids = np.asarray(self.hand.spreads_like(like), dtype=np.int64)
        n_c, n_s = len(Tg), len(spread_ids)
        self.cloud_data(cloud)
        T_wh = Tg @ self.T_tcp_hand  # (C, 4, 4)
        grasps: list[Grasp | None] = [None] * n_c
        reasons = ["no contact"] * n_c
        if n_c == 0:
            return grasps, reasons
        # Fewer than two cloud points within the hand's reach: nothing to touch.
        live = self._live(T_wh)
        if len(live) == 0:
            return grasps, reasons
        # Closings: every live candidate x spread.
        kc = np.repeat(live, n_s)  # candidate of each closing
        ks = np.tile(spread_ids, len(live))  # spread of each closing
        tries = self._all_attempts(T_wh[kc], ks, n_s, support_z_m, cloud)
        for i, c in enumerate(live):
            best: tuple[tuple[int, float], _Attempt, int, list] | None = None
            found: list[str] = []
            for s in range(n_s):
                for entry in tries[i * n_s + s]:
                    if isinstance(entry, str):
                        found.append(entry)
                        continue
                    att, j = entry
                    r = att.results[j]
                    if isinstance(r, str):
                        found.append(r)
                    elif best is None or r[0] > best[0]:
                        best = (r[0], att, r[1], r[2])
            if best is not None:
                att = best[1]
                assert att.closings is not None
                grasps[c], reasons[c] = self._grasp(att.closings, best[2], best[3]), ""
                continue
            # The most telling reason: a collision or support hit before a missing contact.
            for reason in REASONS:
                if reason in found:
                    reasons[c] = reason
                    break
        return grasps, reasons

    def _all_attempts(
        self, T_wh: Float, ks: Int, n_s: int, support_z_m: float, cloud: SurfaceCloud
    ) -> list[list[tuple[_Attempt, int] | str]]:
        """Every closing (n: the poses x ``n_s`` spreads ``ks``, pose by pose) at its pose,
        then as the reference follows it up: retreated when a finger stopped on the support,
        levelled when its pre-shapes went through the support, and a levelled pose retreated
        in turn. Per closing, its attempts in the reference's order: (pass, index in it), or
        "no contact" for a pose with nothing in reach."""
        hand = self.hand
        n = len(T_wh)
        tries: list[list[tuple[_Attempt, int] | str]] = [[] for _ in range(n)]
        # Passes of closings: the poses; then their retreats and levelled poses together (a
        # closing has at most one of the two: a retreat needs a pre-shape clear of the
        # support, a levelled pose one that is not); then the levelled poses' retreats.
        # Fewer, larger passes; each closing's attempts stay in the reference's order.
        todo: list[tuple[Int, Float, Int]] = [(np.arange(n), T_wh, np.full(n, _POSE))]
        key0 = 0
        while todo:
            ids, T, kind = todo.pop(0)
            if np.any(kind != _POSE):  # the poses were checked for points in reach already
                ok = np.zeros(len(ids), dtype=bool)
                ok[self._live(T)] = True
                for k in ids[~ok]:
                    tries[int(k)].append("no contact")
                ids, T, kind = ids[ok], T[ok], kind[ok]
            if len(ids) == 0:
                continue
            # Palm tests are remembered per pose: a pose's spreads share theirs.
            if np.all(kind == _POSE):
                keys = np.asarray(ids // n_s, dtype=np.int64)
            else:
                keys = key0 + np.arange(len(ids))
            key0 = max(key0, int(keys.max()) + 1) + n
            att = self._attempt(T, keys, ks[ids], support_z_m, cloud)
            for j, k in enumerate(ids):
                tries[int(k)].append((att, j))
            nxt: list[tuple[Int, Float, Int]] = []
            sel = np.flatnonzero((att.retreat > 0) & (kind != _RETREAT))
            if len(sel):
                back = retreated(T[sel], att.retreat[sel])
                nxt.append((ids[sel], back, np.full(len(sel), _RETREAT)))
            if hand.max_level_rad > 0:
                sel = np.flatnonzero(att.blocked & (kind == _POSE))
                if len(sel):
                    T_l, ok = levelled(T[sel], self.spec.T_hand_tcp, hand.max_level_rad)
                    if ok.any():
                        nxt.append((ids[sel[ok]], T_l[ok], np.full(int(ok.sum()), _LEVEL)))
            if nxt:
                todo.append(
                    (
                        np.concatenate([x[0] for x in nxt]),
                        np.concatenate([x[1] for x in nxt]),
                        np.concatenate([x[2] for x in nxt]),
                    )
                )
        return tries

    def _live(self, T_wh: Float) -> Int:
        """Indices of the hand poses (n, 4, 4) with at least two cloud points in reach."""
        assert self._data is not None
        n_near = self._data.tree.query_ball_point(
            T_wh[:, :3, 3], self.hand._reach_m, return_length=True
        )
        return np.flatnonzero(np.asarray(n_near) >= 2)

    def _attempt(
        self, T_wh: Float, keys: Int, ks: Int, support_z_m: float, cloud: SurfaceCloud
    ) -> _Attempt:
        """Close n closings at hand poses ``T_wh`` (n, 4, 4) with spreads ``ks`` (n,); ``keys``
        (n,) name each pose for the palm test (closings of one pose share it). Per closing:
        a reason, or (key, closing index, contacts) of a closing that holds."""
        n = len(T_wh)
        idx = np.arange(n)
        kp, why = self._preshapes(T_wh, idx, ks, support_z_m, cloud, keys)
        done = np.flatnonzero(kp >= 0)
        results: list[str | tuple[tuple[int, float], int, list]] = list(why)
        retreat = np.zeros(n)
        blocked = (kp < 0) & (np.array(why, dtype=object) == "support")
        if len(done) == 0:
            return _Attempt(results, None, retreat, blocked)
        b = self._close(T_wh, done, ks[done], kp[done], support_z_m)
        retreat[done] = b.retreat
        for j, k in enumerate(done):
            if b.holds[j].sum() < 2:
                results[k] = "no contact"
                continue
            contacts = self._contacts(b, j)
            d = np.array([c[2] for c in contacts])  # pressing directions
            nrm = np.array([c[1] for c in contacts])  # outward surface normals
            if len(contacts) < 2:
                results[k] = "no contact"
            elif b.low[j]:
                results[k] = "support"
            elif not self.hand.opposes(d, nrm):
                results[k] = "no opposition"
            else:
                press = -np.einsum("ij,ij->i", d, nrm)
                # More contacts first, then fingers that press straight into the surface.
                results[k] = ((len(contacts), float(press.mean())), j, contacts)
        return _Attempt(results, b, retreat, blocked)

    def _preshapes(
        self,
        T_wh: Float,
        kc: Int,
        ks: Int,
        support_z_m: float,
        cloud: SurfaceCloud,
        keys: Int | None = None,
    ) -> tuple[Int, list[str]]:
        """Per closing, the first pre-shape clear of the support and the cloud (-1 if none)
        and, for those, the first pre-shape's reason. Closing k is at pose ``T_wh[kc[k]]``;
        the palm test is remembered per ``keys[kc[k]]`` (default: ``kc[k]``)."""
        n_k, n_p = len(kc), len(self.pre)
        chosen = np.full(n_k, -1, dtype=np.int64)
        why = [""] * n_k
        palm_blocked: dict[int, bool] = {}
        todo = np.arange(n_k)
        for p in range(n_p):
            if len(todo) == 0:
                break
            T = T_wh[kc[todo]][:, None] @ self.pre_poses[ks[todo], p]  # (n, L, 4, 4)
            reason = np.full(len(todo), "", dtype=object)
            low = self._below(T, support_z_m, final=False)
            reason[low] = "support"
            rest = np.flatnonzero(~low)
            hit = np.zeros(len(rest), dtype=bool)
            for li, link in enumerate(self.links):
                sub = np.flatnonzero(~hit)
                if len(sub) == 0:
                    break
                hit[sub] |= self.link_hits(link, T[rest[sub], li]) > 0
            reason[rest[hit]] = "collision"
            # The palm swallowing a thin part: tested once per pose, all new poses at once.
            js = rest[~hit]
            cs = kc[todo[js]]
            ids = cs if keys is None else keys[cs]
            fresh = {int(k): int(c) for k, c in zip(ids, cs, strict=True) if k not in palm_blocked}
            if fresh:
                inside = self._palms_inside(T_wh[list(fresh.values())], cloud)
                palm_blocked.update(zip(fresh, inside.tolist(), strict=True))
            reason[js[[palm_blocked[int(k)] for k in ids]]] = "collision"
            clear = reason == ""
            chosen[todo[clear]] = p
            for j in np.flatnonzero(~clear):
                if not why[todo[j]]:
                    why[todo[j]] = str(reason[j])
            todo = todo[~clear]
        return chosen, why

    def _lowest_z(self, T_world_link: Float) -> Float:
        """Lowest world z of the hand for link poses (n, L, 4, 4)."""
        z = np.full(len(T_world_link), np.inf)
        for li, link in enumerate(self.links):
            hv = self.hand.geometry[link].hull_vertices
            T = T_world_link[:, li]
            z = np.minimum(z, (T[:, 2, :3] @ hv.T).min(axis=1) + T[:, 2, 3])
        return z

    def _below(self, T_world_link: Float, support_z_m: float, final: bool) -> Bool:
        """:meth:`EigengraspHand._below_support` for link poses (n, L, 4, 4): (n,)."""
        hand = self.hand
        if not hand.fingers_stop_at_support:
            return self._lowest_z(T_world_link) < support_z_m
        out = np.zeros(len(T_world_link), dtype=bool)
        for li, link in enumerate(self.links):
            level = support_z_m + hand._support_allowance(link, final)
            out |= self._hull_below(T_world_link[:, li], link, level)
        return out

    def _on_support(self, T_world_link: Float, link: str, support_z_m: float) -> Bool:
        """Whether ``link`` at world poses (n, 4, 4) is within the contact band of the support
        plane (or below it): the plane stops the finger there."""
        return self._hull_below(T_world_link, link, support_z_m + self.hand.contact_band_m)

    def _hull_below(self, T_world_link: Float, link: str, level: float) -> Bool:
        """Whether the lowest point of ``link``'s support hull at world poses (n, 4, 4) lies
        below ``level`` (:func:`hull_lowest_z`). A pose whose bounding sphere of the hull stays
        above it cannot: only the others are tested vertex by vertex (1 um of slack for the
        round-off of the sphere's test)."""
        c, r = self.hull_sphere[link]
        low = T_world_link[:, 2, :3] @ c + T_world_link[:, 2, 3] - r < level + 1e-6
        out = np.zeros(len(T_world_link), dtype=bool)
        rows = np.flatnonzero(low)
        if len(rows):
            out[rows] = hull_lowest_z(T_world_link[rows], self.hand.support_hulls[link]) < level
        return out

    def _palms_inside(self, T_world_hand: Float, cloud: SurfaceCloud) -> Bool:
        """Whether a cloud point lies inside a palm link, for hand poses (m, 4, 4): (m,). The
        reference's last pre-shape test; the palm does not move, so it holds for every
        pre-shape of the pose. One KD-tree query for all poses, then one inside test for
        all the points found."""
        assert self._data is not None
        hand = self.hand
        m = len(T_world_hand)
        out = np.zeros(m, dtype=bool)
        poses = self.pre_poses[0, 0]
        for link in self.spec.palm_links:
            geom = hand.geometry.get(link)
            if geom is None or m == 0:
                continue
            T = T_world_hand @ poses[self.link_index[link]]  # (m, 4, 4)
            centre = T[:, :3, :3] @ geom.center + T[:, :3, 3]
            found = self._data.tree.query_ball_point(centre, geom.radius)
            counts = np.fromiter((len(x) for x in found), dtype=np.int64, count=m)
            if counts.sum() == 0:
                continue
            idx = np.concatenate([np.asarray(x, dtype=np.int64) for x in found])
            owner = np.repeat(np.arange(m), counts)
            pts = cloud.points_world[idx]
            # The reference looks only at points within the hand's reach of its origin.
            keep = np.linalg.norm(pts - T_world_hand[owner, :3, 3], axis=1) <= hand._reach_m
            pts, owner = pts[keep], owner[keep]
            local = np.einsum("ni,nij->nj", pts - T[owner, :3, 3], T[owner, :3, :3])
            out[owner[geom.inside(local, -hand.collision_margin_m)]] = True
        return out

    def _mixed(self, a0: Float, close: Float) -> Float:
        """Joint vectors (n, D) with finger f's closing joints at amplitude ``close[:, f]``
        and the other eigengrasps at ``a0`` (n, E)."""
        spec, hand = self.spec, self.hand
        n, n_f = close.shape
        a = np.repeat(a0[:, None], n_f, axis=1)
        a[..., self.ci] = close
        per_finger = spec.posture(a)  # (n, F, D)
        q = spec.posture(a0).copy()
        for f, finger in enumerate(self.fingers):
            joints = hand._closing[finger.name]
            q[:, joints] = per_finger[:, f][:, joints]
        return spec.follow_mimics(q)

    def _counts(self, T_wh: Float, poses: Float, link_ids: list[int]) -> Int:
        """Band counts (n, len(link_ids)) of links ``link_ids`` for hand poses ``T_wh``
        (n, 4, 4) and link poses ``poses`` (n, L, 4, 4) in the hand frame."""
        out = np.zeros((len(T_wh), len(link_ids)), dtype=np.int64)
        for j, li in enumerate(link_ids):
            out[:, j] = self.link_hits(self.links[li], T_wh @ poses[:, li])
        return out

    def _close(self, T_wh_c: Float, kc: Int, ks: Int, kp: Int, support_z_m: float) -> _Closings:
        """The coarse pass, the bisection and the contacts of closings with a pre-shape."""
        hand = self.hand
        n, n_f = len(kc), len(self.fingers)
        T_wh = T_wh_c[kc]  # (n, 4, 4)
        steps = self.steps[kp]  # (n, T)
        lo, hi = self.pre[kp], self.hi
        a0 = self.a0[ks, kp]  # (n, E)
        static_ids = [
            [self.link_index[x] for x in fl if x not in self.moving] for fl in self.finger_links
        ]
        moving_ids = [
            [self.link_index[x] for x in fl if x in self.moving] for fl in self.finger_links
        ]
        # Coarse pass, step by step; a finger is tested until its first touching step. Links
        # the closing does not move are tested once, at the first step (as the reference).
        stop_at_support = hand.fingers_stop_at_support
        first = np.full((n, n_f), -1, dtype=np.int64)
        static_hit = np.zeros((n, n_f), dtype=bool)
        all_rows = np.arange(n)
        for f in range(n_f):
            if static_ids[f]:
                poses = self.step_poses[ks, kp, 0]
                static_hit[:, f] = (self._counts(T_wh, poses, static_ids[f]) > 0).any(axis=1)
        first[static_hit] = 0
        # A few closings (the refinement's) test several steps per call: their time goes into
        # the calls, not the points; many test one step per call and stop at the first touch.
        n_t = steps.shape[1]
        n_b = max(1, min(n_t, STEP_BATCH // max(n, 1)))
        for t0 in range(0, n_t, n_b):
            block = np.arange(t0, min(t0 + n_b, n_t))
            for f in range(n_f):
                rows = all_rows[first[:, f] < 0]
                if len(rows) == 0 or not moving_ids[f]:
                    continue
                poses = self.step_poses[ks[rows][:, None], kp[rows][:, None], block[None]]
                poses = poses.reshape(len(rows) * len(block), -1, 4, 4)  # closing by closing
                T_rows = np.repeat(T_wh[rows], len(block), axis=0)
                touching = np.zeros(len(T_rows), dtype=bool)
                if stop_at_support:  # the support stops a finger as the cloud does
                    for li in moving_ids[f]:
                        T = T_rows @ poses[:, li]
                        touching |= self._on_support(T, self.links[li], support_z_m)
                for li in moving_ids[f]:
                    sub = np.flatnonzero(~touching)
                    if len(sub) == 0:
                        break
                    T = T_rows[sub] @ poses[sub, li]
                    touching[sub] |= self.link_hits(self.links[li], T) > 0
                touching = touching.reshape(len(rows), len(block))
                hit = touching.any(axis=1)
                first[rows[hit], f] = block[touching[hit].argmax(axis=1)]
        touching = first >= 0
        hit = np.where(touching, np.take_along_axis(steps, np.maximum(first, 0), axis=1), np.nan)
        free = np.where(
            touching, np.take_along_axis(steps, np.maximum(first - 1, 0), axis=1), np.nan
        )
        # Bisection of every touching finger of every closing at once.
        for _ in range(hand.bisections):
            rows = np.flatnonzero(touching.any(axis=1))
            if len(rows) == 0:
                break
            mid = np.where(touching[rows], 0.5 * (free[rows] + hit[rows]), hi)
            poses = self._link_poses(self._mixed(a0[rows], mid))
            t_now = static_hit[rows].copy()
            for f in range(n_f):
                sel = np.flatnonzero(touching[rows, f] & ~t_now[:, f])
                if len(sel) and moving_ids[f] and stop_at_support:
                    for li in moving_ids[f]:
                        T = T_wh[rows[sel]] @ poses[sel, li]
                        t_now[sel, f] |= self._on_support(T, self.links[li], support_z_m)
                    sel = sel[~t_now[sel, f]]
                if len(sel) and moving_ids[f]:
                    counts = self._counts(T_wh[rows[sel]], poses[sel], moving_ids[f])
                    t_now[sel, f] |= (counts > 0).any(axis=1)
            m = touching[rows]
            hit[rows] = np.where(m & t_now, mid, hit[rows])
            free[rows] = np.where(m & ~t_now, mid, free[rows])
        stop = np.where(touching, hit, hi)  # a finger that touches nothing closes fully
        q_final = self._mixed(a0, stop)
        q_press = self._mixed(a0, np.minimum(hi, stop + 0.02 * (hi - lo)[:, None]))
        poses_final = self._link_poses(q_final)
        T_final = T_wh[:, None] @ poses_final  # (n, L, 4, 4) world
        low = self._below(T_final, support_z_m, final=True)
        # The link of each finger with the most points in the band (first on a tie).
        nearest = np.full((n, n_f), -1, dtype=np.int64)
        for f in range(n_f):
            ids = self.finger_ids[f]
            rows = np.flatnonzero(touching[:, f])
            if not ids or len(rows) == 0:
                continue
            counts = self._counts(T_wh[rows], poses_final[rows], ids)
            best = counts.argmax(axis=1)
            ok = counts[np.arange(len(rows)), best] > 0
            nearest[rows[ok], f] = np.asarray(ids)[best[ok]]
        holds = np.zeros((n, n_f), dtype=bool)
        for f in range(n_f):
            for li in self.contact_ids[f]:
                holds[:, f] |= nearest[:, f] == li
        poses_press = self._link_poses(q_press)
        # A finger that stopped touching no cloud point stopped on the support: the retreat
        # that lifts the fingers' sweep off it (the reference's, to the last bit).
        retreat = np.zeros(n)
        rows = np.flatnonzero((touching & (nearest < 0)).any(axis=1))
        if hand.max_retreat_m > 0 and len(rows):
            mids = [li for li, link in enumerate(self.links) if link in self.moving]
            sweep = self.step_poses[ks[rows], kp[rows]][:, :, mids]  # (r, T, M, 4, 4)
            hulls = [hand.support_hulls[self.links[li]] for li in mids]
            low_z = sweep_lowest_z(T_wh[rows], sweep, hulls)
            retreat[rows] = retreat_m(
                low_z, T_wh[rows, 2, 2], support_z_m, hand.contact_band_m, hand.max_retreat_m
            )
        batch = _Closings(
            T_wh,
            T_final,
            poses_final,
            poses_press,
            nearest,
            touching & holds,
            stop,
            touching,
            a0,
            q_final,
            self.q0[ks, kp],
            low,
            retreat,
        )
        return batch

    def _contacts(self, b: _Closings, k: int) -> list[tuple[Int, Float, Float, str, str]]:
        """Contacts (cloud points, normal, pressing direction, link, finger) of closing
        ``k``."""
        out = []
        for f in np.flatnonzero(b.holds[k]):
            li = int(b.nearest[k, f])
            contact = self._contact(
                self.links[li], b.T_wh[k], b.poses_final[k, li], b.poses_press[k, li]
            )
            if contact is not None:
                out.append((*contact, self.links[li], self.fingers[f].name))
        return out

    def _grasp(self, b: _Closings, k: int, contacts: list) -> Grasp:
        """The grasp of closing ``k`` with its ``contacts``."""
        a_final = b.a0[k].copy()
        a_final[self.ci] = float(np.mean(b.stop[k, b.touching[k]]))  # fingers stop apart
        return Grasp(
            T_world_gripper=b.T_wh[k] @ self.spec.T_hand_tcp,
            amplitudes=a_final,
            joint_positions=b.q_final[k],
            contacts_world=np.array([self._contact_point(b.T_wh[k], c[0]) for c in contacts]),
            contact_normals_world=np.array([c[1] for c in contacts]),
            finger_directions_world=np.array([c[2] for c in contacts]),
            contact_links=tuple(c[3] for c in contacts),
            contact_fingers=tuple(c[4] for c in contacts),
            pregrasp_amplitudes=b.a0[k],
            pregrasp_joint_positions=b.q_start[k],
        )

    def _link_poses(self, q: Float) -> Float:
        """Link poses (n, L, 4, 4) in the hand frame for joint vectors ``q`` (n, D)."""
        return self._stack(link_poses(self.spec, q), (len(q),))

    def _nearest_link(self, T_world_link: Float, f: int, static_touch: bool) -> str | None:
        """The finger's link with the most points in the band at the final posture (the
        first in the finger's order on a tie), None if none touches."""
        best, best_d = None, np.inf
        for link in self.finger_links[f]:
            li = self.link_index[link]
            count = int(self.link_hits(link, T_world_link[li][None])[0])
            d = -count if count > 0 else np.inf
            if d < best_d:
                best, best_d = link, d
        return best

    def _contact(
        self, link: str, T_world_hand: Float, T_hand_link: Float, T_hand_link_press: Float
    ) -> tuple[Int, Float, Float] | None:
        """The reference's contact of ``link``: the cloud points within 1.5 bands of its
        points (their mean is the contact point, :meth:`_contact_point`), their median
        normal, and the motion of its touching points toward the pressed posture (world).

        Computed in the hand frame, in the reference's order of points and operations, so
        the numbers agree to the last bit: the fused clouds come from a voxel grid, where a
        contact point's nearest cloud point (P2 reads it) is often a tie that the last bit
        decides.
        """
        assert self._data is not None
        cloud = self._data.cloud
        ch = self.chunks[link]
        T_world_link = T_world_hand @ T_hand_link
        near = self._data.near.near(_apply(T_world_link[None], ch.centres)[0])
        sel = np.sort(ch.order[near[ch.chunk_of]])  # candidates, in the link's own order
        if len(sel) == 0:
            return None
        pts = self.hand.geometry[link].points
        p = np.einsum("ij,mj->mi", T_hand_link[:3, :3], pts) + T_hand_link[:3, 3]
        p_world = transform_points(T_world_hand, p[sel])
        radius = self.hand.contact_band_m * 1.5
        # The nearest neighbour says which points have any within the radius (one vectorised
        # query); only those ask for all of theirs.
        d, _ = self._data.tree.query(p_world, distance_upper_bound=radius * (1 + 1e-9))
        cand = np.flatnonzero(np.isfinite(d))
        nb = self._data.tree.query_ball_point(p_world[cand], radius)
        keep = [i for i, x in enumerate(nb) if len(x) > 0]
        if not keep:
            return None
        touching = sel[cand[keep]]
        idx = np.unique(np.concatenate([np.asarray(nb[i], dtype=np.int64) for i in keep]))
        nrm = column_median(cloud.normals_world[idx])
        n_norm = np.linalg.norm(nrm)
        if n_norm < 1e-9:
            return None
        Tp = T_hand_link_press
        p2 = np.einsum("ij,mj->mi", Tp[:3, :3], pts) + Tp[:3, 3]
        motion = (p2[touching] - p[touching]).mean(axis=0)
        m_norm = np.linalg.norm(motion)
        if m_norm < 1e-9:  # at the end of its range: the finger presses toward the contact
            motion = self._contact_point(T_world_hand, idx, frame="hand") - p[touching].mean(axis=0)
            m_norm = np.linalg.norm(motion)
            if m_norm < 1e-9:
                return None
        return idx, nrm / n_norm, T_world_hand[:3, :3] @ (motion / m_norm)

    def _contact_point(self, T_world_hand: Float, idx: Int, frame: str = "world") -> Float:
        """The mean of the cloud points ``idx``, worked out in the hand frame as the
        reference does: the whole cloud moved to the hand frame (the same rows of a smaller
        product can differ in the last bit), then the mean, then back to the world. Only the
        chosen closing needs it."""
        assert self._data is not None
        pts = transform_points(invert(T_world_hand), self._data.cloud.points_world)
        c_hand = pts[idx].mean(axis=0)
        return c_hand if frame == "hand" else transform_points(T_world_hand, c_hand[None])[0]
