"""Eigengrasp closing of any hand described by a ``hand.yaml`` (Ciocarlie 2007; paper III-D).

From the pre-shape, the hand moves along its closing eigengrasp. Each finger stops where it
first touches the cloud (its links come within ``contact_band_m`` of a cloud point), as the
BarrettHand's breakaway clutches stop a finger whose proximal link is blocked while the others
go on; a hand with a spread eigengrasp tries several spread amplitudes and keeps the closing
with the most contacts. The support plane stops a finger as the cloud does (a finger whose
moving links come within ``contact_band_m`` of the plane stops there, touching the table, not
the object): a real hand closing on a flat object lying on a table has its fingertips meet
the table and slide or stall there. When a finger stopped on the support, the hand retreats
along its approach (at most ``max_retreat_m``) until the lowest point of its fingers' closing
sweep grazes the plane, and closes again there; the better of the two closings is kept (as
the Panda retreats, ``panda.py``). A candidate whose pre-shape goes through the support is
tried again levelled (approaching straight down, as the Panda levels over a flat object). A
candidate is rejected when any link starts inside the
cloud (``collision``), the pre-shape comes within ``contact_band_m`` of the support plane or
the closed palm goes below it (``support``), the fingers' pressing directions do not oppose
each other or the contacts' friction cones about their surface normals cannot balance (``no
opposition``: they push the object into the table or along it),
or fewer than two fingers touch the object with a contact link (``no contact``).

Everything is in the hand (root link) frame; each closing is computed for all steps of the
eigengrasp at once (batched forward kinematics, one lookup of every finger point in a voxel
band of the cloud), then bisected
to ``contact_band_m / 2`` around the first touching step.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls
from scipy.spatial import cKDTree

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.geometry import column_median, invert, transform_points
from taskgrasp_core.hands import LinkGeometry, link_geometry, link_poses, load_hand
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import Grasp, GripperSpec, SurfaceCloud
from taskgrasp_core.validation import Range, checked

if TYPE_CHECKING:
    from taskgrasp_plugins.grippers.eigengrasp_batch import BatchClosing

Float = NDArray[np.float64]
Bool = NDArray[np.bool_]
HANDS_DIR = Path(__file__).resolve().parent / "hands"


class BandGrid:
    """Voxels within ``band_m`` of a cloud, built once per cloud: whether a point touches
    the cloud is one array lookup (a KD-tree query per link point and closing step cost
    more than the rest of the closing together).

    Args:
        points_world: (N, 3) cloud points.
        band_m: contact band.
        voxel_m: voxel edge (half the band by default).
    """

    def __init__(self, points_world: Float, band_m: float, voxel_m: float | None = None) -> None:
        self.voxel_m = voxel_m or band_m / 2.0
        r = int(np.ceil(band_m / self.voxel_m))
        self.origin = points_world.min(axis=0) - (r + 1) * self.voxel_m
        idx = np.floor((points_world - self.origin) / self.voxel_m).astype(np.int64)
        shape = idx.max(axis=0) + r + 2
        g = np.arange(-r, r + 1)
        ball = (g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2) <= r * r
        # The dilation of the occupied voxels by the ball, written voxel by voxel: the same
        # mask as scipy's binary_dilation, ten times faster on a 1 mm grid.
        # The grid's margin (r + 1 voxels) keeps every offset inside, so flat indices work.
        dims = tuple(int(v) for v in shape)
        occupied = np.unique(np.ravel_multi_index(idx.T, dims))
        offsets = np.ravel_multi_index((np.argwhere(ball) - r + r + 1).T, dims) - (
            np.ravel_multi_index((r + 1, r + 1, r + 1), dims)
        )
        flat = np.zeros(int(np.prod(dims)), dtype=bool)
        flat[(occupied[:, None] + offsets[None, :]).ravel()] = True
        self.mask = flat.reshape(dims)
        self.shape = np.array(self.mask.shape)
        self._padded = np.pad(self.mask, 1)

    def touches(self, points_world: Float) -> NDArray[np.bool_]:
        """Mask of ``points_world`` (..., 3) within the band of the cloud."""
        return grid_lookup(self._padded, self.origin, self.voxel_m, points_world)


def grid_lookup(padded: NDArray[np.bool_], origin: Float, voxel_m: float, points: Float) -> NDArray:
    """A voxel mask at ``points`` (..., 3); points outside the grid read False.

    ``padded`` is the mask with one more False voxel on every side (``np.pad(mask, 1)``): a
    point outside the grid is clipped onto that layer instead of being tested and masked out,
    which halves the time of a lookup.
    """
    idx = np.floor((points - origin) / voxel_m).astype(np.int64)
    idx += 1
    dims = padded.shape
    np.maximum(idx, 0, out=idx)
    np.minimum(idx, (dims[0] - 1, dims[1] - 1, dims[2] - 1), out=idx)
    flat = (idx[..., 0] * dims[1] + idx[..., 1]) * dims[2] + idx[..., 2]
    return padded.reshape(-1)[flat]


# Edges of the pyramid that stands for a contact's friction cone (:func:`cone_edges`).
FRICTION_CONE_EDGES = 8
# Friction cones whose hull comes this near the origin balance (the least squares' round-off).
CONE_TOLERANCE = 1e-9
# Rejection reasons, the most telling first: a candidate rejected for several (at several
# spreads) is counted under the first of them.
REASONS = ("collision", "support", "no opposition", "no contact")
# How far above the support band the retreat puts the lowest point of the fingers' sweep.
SWEEP_MARGIN_M = 0.0005
# A retreat along the approach raises the hand by -approach_z per metre; below this the
# approach is too nearly horizontal for a retreat to lift the fingers off the support.
MIN_RETREAT_RISE = 0.3


def imbalance(directions: Float) -> float:
    """How far the contacts' pressing directions (k, 3) are from balancing: the distance from
    the origin to their convex hull (0: some positive combination of them cancels, the
    fingers squeeze the object between them; 1: they all push the same way, so only the table
    or the palm holds the object against them).

    Exact: the nearest point of every face of the hull (every subset of the directions) to
    the origin, kept where its barycentric weights are all positive; points and segments in
    closed form, larger faces by least squares.
    """
    d = np.asarray(directions, dtype=np.float64)
    k = len(d)
    best = float(np.min(np.sqrt(np.einsum("ij,ij->i", d, d)))) if k else np.inf
    rows = d.tolist()  # a few 3-vectors: plain floats are faster than numpy here
    for i in range(k):
        for j in range(i + 1, k):
            a, b = rows[i], rows[j]
            e = [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
            ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
            if ee > 0:
                t = min(max(-(a[0] * e[0] + a[1] * e[1] + a[2] * e[2]) / ee, 0.0), 1.0)
                p = [a[0] + t * e[0], a[1] + t * e[1], a[2] + t * e[2]]
                best = min(best, math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]))
    for mask in range(1, 1 << k):
        idx = [i for i in range(k) if mask >> i & 1]
        if len(idx) < 3:
            continue
        sub = d[idx]
        # The nearest point of the affine hull: sub[0] + E w, with E the edges from sub[0].
        E = (sub[1:] - sub[0]).T
        if len(idx) == 3:  # a triangle: the 2 x 2 normal equations, solved in closed form
            g = E.T @ E
            det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
            if det <= 1e-12 * max(g[0, 0] * g[1, 1], 1e-300):
                continue  # degenerate: its segments were tested above
            r = -(E.T @ sub[0])
            w = np.array(
                [(g[1, 1] * r[0] - g[0, 1] * r[1]) / det, (g[0, 0] * r[1] - g[1, 0] * r[0]) / det]
            )
        else:
            w, *_ = np.linalg.lstsq(E, -sub[0], rcond=None)
        if np.all(w >= -1e-12) and w.sum() <= 1.0 + 1e-12:
            best = min(best, float(np.linalg.norm(sub[0] + E @ w)))
    return best


def cone_edges(normals: Float, mu: float, n_edges: int = FRICTION_CONE_EDGES) -> Float:
    """Unit edges (k * n_edges, 3) of the friction cones at contacts with outward surface
    ``normals`` (k, 3): each cone is around the inward normal, the force a contact can press
    the object with, of half-angle ``atan(mu)``, as the pyramid of ``n_edges`` edges inscribed
    in it (slightly narrower than the cone, so a closing it balances the cone balances too)."""
    n = np.asarray(normals, dtype=np.float64)
    u = -n / np.sqrt(np.einsum("ij,ij->i", n, n))[:, None]
    # Tangents: t1 = u x e_i for the world axis e_i least aligned with u, then t2 = u x t1.
    e = np.eye(3)[np.argmin(np.abs(u), axis=1)]
    t1 = _cross_rows(u, e)
    t1 /= np.sqrt(np.einsum("ij,ij->i", t1, t1))[:, None]
    t2 = _cross_rows(u, t1)
    c, s = _edge_angles(n_edges)
    # u, t1, t2 are orthonormal: every edge u + mu (cos t1 + sin t2) is sqrt(1 + mu^2) long.
    edges = u[:, None, :] + mu * (c[:, None] * t1[:, None, :] + s[:, None] * t2[:, None, :])
    return (edges / math.sqrt(1.0 + mu * mu)).reshape(-1, 3)


def _cross_rows(a: Float, b: Float) -> Float:
    """Row-wise cross products of (k, 3) arrays (``np.cross`` costs more than the rest of a
    cone's edges)."""
    return np.stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ],
        axis=1,
    )


@functools.lru_cache(maxsize=8)
def _edge_angles(n_edges: int) -> tuple[Float, Float]:
    """cos and sin of the pyramid's ``n_edges`` edge angles about the cone axis."""
    phi = 2.0 * np.pi * np.arange(n_edges) / n_edges
    return np.cos(phi), np.sin(phi)


def cone_imbalance(normals: Float, mu: float, n_edges: int = FRICTION_CONE_EDGES) -> float:
    """How far the contacts' friction cones (:func:`cone_edges`) are from balancing: the
    distance from the origin to the convex hull of their unit edges. 0: some forces, each
    inside its contact's cone, sum to zero, so the contacts squeeze the object between them
    with nothing else to push against; > 0: every combination of them pushes the object one
    way (fingertips on a top face push it into the table, which the lift takes away).

    The nearest point of the hull is ``E.T w`` with ``w >= 0``, ``sum w = 1``; it is found as
    the non-negative least squares ``min |E.T w|^2 + (sum w - 1)^2`` scaled to ``sum w = 1``:
    writing ``w = s v`` with ``sum v = 1``, the best ``s`` leaves ``|E.T v|^2 / (1 +
    |E.T v|^2)``, which grows with ``|E.T v|``, so the same ``v`` minimises both.
    """
    return _hull_distance(cone_edges(normals, mu, n_edges))


def _hull_distance(edges: Float) -> float:
    """Distance from the origin to the convex hull of ``edges`` (m, 3) (:func:`cone_imbalance`)."""
    if len(edges) == 0:
        return np.inf
    A = np.vstack([edges.T, np.ones((1, len(edges)))])
    w, _ = nnls(A, np.array([0.0, 0.0, 0.0, 1.0]))
    s = float(w.sum())
    if s <= 0.0:
        return 1.0
    return float(np.linalg.norm(edges.T @ (w / s)))


def cones_balance(normals: Float, mu: float, n_edges: int = FRICTION_CONE_EDGES) -> bool:
    """Whether the friction cones balance: :func:`cone_imbalance` at most
    :data:`CONE_TOLERANCE`. Most closings that do not are told apart without the least
    squares: when every edge has a positive component along the mean inward normal ``m``
    (beyond the tolerance), the plane across ``m`` separates the hull from the origin, which
    is then at least that far away (fingertips on a top face: every edge points down)."""
    edges = cone_edges(normals, mu, n_edges)
    if len(edges) == 0:
        return False
    m = -np.asarray(normals, dtype=np.float64).sum(axis=0)
    m_norm = float(np.sqrt(m @ m))
    if m_norm > 0.0 and float((edges @ m).min()) > CONE_TOLERANCE * m_norm:
        return False
    return _hull_distance(edges) <= CONE_TOLERANCE


def hull_lowest_z(T_world_link: Float, hull_vertices: Float) -> Float:
    """Lowest world z of a link's hull vertices (V, 3) for link poses (..., 4, 4): (...).

    The one formula both closings (:class:`EigengraspHand` and the batch) use, so a finger
    stops at the support plane at the same step in both, to the last bit."""
    return (T_world_link[..., 2, :3] @ hull_vertices.T).min(axis=-1) + T_world_link[..., 2, 3]


def hull_corners(points: Float) -> Float:
    """The corners of the convex hull of ``points`` (V, 3), in their order: a link's lowest
    point in any pose is one of them, so the support tests read these few instead of every
    piece's vertices. All of ``points`` where they span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return points[np.sort(ConvexHull(points).vertices)]
    except (QhullError, ValueError):
        return points


def sweep_lowest_z(T_world_hand: Float, poses: Float, hulls: Sequence[Float]) -> Float:
    """Lowest world z the moving finger links reach along a closing sweep.

    Args:
        T_world_hand: (n, 4, 4) hand poses.
        poses: (n, T, M, 4, 4) the M moving links at the T coarse closing steps, hand frame.
        hulls: M hull vertex arrays (V_m, 3), in the order of ``poses``' links.

    Returns:
        (n,) the lowest z over the steps and links.
    """
    T = T_world_hand[:, None, None] @ poses
    low = np.full(len(T_world_hand), np.inf)
    for m, hv in enumerate(hulls):
        low = np.minimum(low, hull_lowest_z(T[:, :, m], hv).min(axis=1))
    return low


def retreat_m(
    low_z: Float, approach_z: Float, support_z_m: float, band_m: float, max_retreat_m: float
) -> Float:
    """How far each hand retreats along its approach (m) so that the lowest point of its
    fingers' sweep ``low_z`` (n,) clears the support band by :data:`SWEEP_MARGIN_M`; 0 where
    no retreat is needed, the approach is too flat (``approach_z`` > -MIN_RETREAT_RISE) or
    the retreat would exceed ``max_retreat_m``."""
    rise = -np.asarray(approach_z, dtype=np.float64)
    need = support_z_m + band_m + SWEEP_MARGIN_M - np.asarray(low_z, dtype=np.float64)
    d = need / np.maximum(rise, MIN_RETREAT_RISE)
    ok = (need > 0) & (rise >= MIN_RETREAT_RISE) & (d <= max_retreat_m)
    return np.where(ok, d, 0.0)


def levelled(T_world_hand: Float, T_hand_tcp: Float, max_level_rad: float) -> tuple[Float, Bool]:
    """Hand poses (n, 4, 4) turned so the approach points straight down, the TCP where it was
    and the closing axis y kept in its vertical plane; and which of them could be levelled
    (tilted by more than 1e-9 rad and at most ``max_level_rad``, y not near vertical)."""
    T_g = T_world_hand @ T_hand_tcp
    z = T_g[:, :3, 2]
    tilt = np.arccos(np.clip(-z[:, 2], -1.0, 1.0))
    y = T_g[:, :3, 1].copy()
    y[:, 2] = 0.0
    n_y = np.linalg.norm(y, axis=1)
    ok = (tilt > 1e-9) & (tilt <= max_level_rad) & (n_y > 0.2)
    y = y / np.maximum(n_y, 1e-12)[:, None]
    down = np.broadcast_to(np.array([0.0, 0.0, -1.0]), y.shape)
    out = T_g.copy()
    out[:, :3, 0] = np.cross(y, down)
    out[:, :3, 1] = y
    out[:, :3, 2] = down
    return out @ invert(T_hand_tcp), ok


def retreated(T_world_hand: Float, d_m: Float) -> Float:
    """Hand poses (n, 4, 4) moved back by ``d_m`` (n,) along their approach (the z axis)."""
    out = np.array(T_world_hand, dtype=np.float64, copy=True)
    out[:, :3, 3] -= d_m[:, None] * out[:, :3, 2]
    return out


class EigengraspHand:
    """A hand from its description, closed along its eigengrasps against a point cloud.

    Args:
        description: path of the hand's ``hand.yaml``, or the name of a shipped hand
            (``plugins/grippers/hands/<name>/hand.yaml``).
        contact_band_m: a link this close to a cloud point touches it.
        collision_margin_m: a cloud point this far inside a link's convex piece at the
            pre-shape is a collision.
        close_steps: coarse steps along the closing eigengrasp (then bisected).
        bisections: bisection steps around the first touching step.
        spread_values: fractions of the spread eigengrasp's range to try (hands with two
            eigengrasps).
        preshape_values: fractions of the closing range to start from, most open first: the
            first whose hand is clear of the cloud and the support is the pre-shape.
        seed_approach: ``palm`` (the TCP at the seed, approaching against its normal, the
            fingers curling around it: how multi-finger hands grasp) or ``finger`` (the first
            finger against the seed, as the paper's parallel jaw; see ``sampling.py``).
        palm_rotations_deg: rotations about the approach axis tried per seed (palm mode);
            they replace the sampler's tilts.
        point_spacing_m: spacing of the surface points of the links.
        max_force_n: finger force; None takes the description's.
        fingers_stop_at_support: a finger whose moving links come within ``contact_band_m``
            of the support plane stops there (False: the closing ignores the support and a
            hand that reaches below it is rejected, the behaviour before issue 10 item 2).
        support_tolerance_m: how far below the support plane a finger may end (twice this:
            a bisection step; the table filter's ``fingertip_clearance_m`` allows 1 mm); the
            palm and the links the closing does not move may not go below it at all, and the
            pre-shape keeps every link ``contact_band_m`` above it.
        max_retreat_m: how far the hand may retreat along its approach when a finger stopped
            on the support (0: never).
        max_imbalance: a closing whose contacts' pressing directions come no nearer than this
            to balancing (:func:`imbalance`) is rejected (``no opposition``): its fingers push
            the object one way, into the table (fingertips on its top) or along it (fingers on
            one side). 0.5 is about a 30 degree friction cone; 1.0 keeps every closing.
        friction_mu: friction coefficient of the contacts' friction cones: a closing whose
            contacts' cones around their inward surface normals cannot balance
            (:func:`cone_imbalance` above ``CONE_TOLERANCE``) is rejected too (``no
            opposition``): fingertips resting on a top face press the object into the table
            and hold nothing once the lift takes the table away. 0.5: the objects' default
            piece friction (``docs/objects.md``; 0.40-0.55 by material) times the
            simulators' ``finger_friction`` 1.0. None: no cone test (before issue 10's
            friction cones).
        max_level_deg: a candidate whose pre-shapes go through the support and whose approach
            is at most this far from straight down is tried again levelled: approaching
            straight down, the TCP where it was (an open BarrettHand reaches 14 cm sideways,
            so a 25 degree tilt puts a fingertip 5 cm into the table); 0: never.
    """

    @checked("gripper")
    def __init__(
        self,
        *,
        description: str = "barrett",
        contact_band_m: Annotated[float, Range(0.0, 0.02, low_open=True)] = 0.002,
        collision_margin_m: Annotated[float, Range(0.0, 0.02)] = 0.001,
        close_steps: Annotated[int, Range(2, 200)] = 12,
        bisections: Annotated[int, Range(0, 20)] = 5,
        spread_values: Annotated[Sequence[float], Range(0.0, 1.0)] = (0.0, 0.5, 1.0),
        preshape_values: Annotated[Sequence[float], Range(0.0, 1.0, high_open=True)] = (
            0.0,
            0.3,
            0.5,
        ),
        seed_approach: str = "palm",
        palm_rotations_deg: Annotated[Sequence[float], Range(-360.0, 360.0)] = (0.0, 60.0, 120.0),
        point_spacing_m: Annotated[float, Range(0.001, 0.05)] = 0.005,
        max_force_n: Annotated[float, Range(0.0, 500.0, low_open=True)] | None = None,
        fingers_stop_at_support: bool = True,
        support_tolerance_m: Annotated[float, Range(0.0, 0.01)] = 0.001,
        max_retreat_m: Annotated[float, Range(0.0, 0.1)] = 0.08,
        max_imbalance: Annotated[float, Range(0.0, 1.0)] = 0.5,
        max_level_deg: Annotated[float, Range(0.0, 90.0)] = 45.0,
        friction_mu: Annotated[float, Range(0.0, 2.0)] | None = 0.5,
    ) -> None:
        path = Path(description)
        if not path.suffix:
            path = HANDS_DIR / description / "hand.yaml"
        if not path.is_file():
            shipped = sorted(p.parent.name for p in HANDS_DIR.glob("*/hand.yaml"))
            raise ConfigError(
                f"gripper.description: {description!r} is neither a hand description file nor "
                f"a shipped hand ({', '.join(shipped)})"
            )
        spec = load_hand(path)
        if max_force_n is not None:
            from dataclasses import replace

            spec = replace(spec, max_force_n=float(max_force_n))
        self.spec: GripperSpec = spec
        self.contact_band_m = contact_band_m
        self.collision_margin_m = collision_margin_m
        self.close_steps = close_steps
        self.bisections = bisections
        self.spread_values = tuple(float(v) for v in spread_values)
        self.preshape_values = tuple(float(v) for v in preshape_values)
        if seed_approach not in ("palm", "finger"):
            raise ConfigError(
                f"gripper.seed_approach: expected 'palm' or 'finger', got {seed_approach!r}"
            )
        self.seed_approach = seed_approach
        self.palm_rotations_deg = tuple(float(v) for v in palm_rotations_deg)
        self.fingers_stop_at_support = bool(fingers_stop_at_support)
        self.support_tolerance_m = float(support_tolerance_m)
        self.max_retreat_m = float(max_retreat_m) if self.fingers_stop_at_support else 0.0
        self.max_imbalance = float(max_imbalance)
        self.max_level_rad = float(np.radians(max_level_deg))
        self.friction_mu = None if friction_mu is None else float(friction_mu)
        if not self.preshape_values or not all(0 <= v < 1 for v in self.preshape_values):
            raise ConfigError(
                f"gripper.preshape_values: expected fractions in [0, 1), got {preshape_values}"
            )
        self.geometry: dict[str, LinkGeometry] = link_geometry(spec, point_spacing_m)
        self.support_hulls = {
            link: hull_corners(g.hull_vertices) for link, g in self.geometry.items()
        }
        self.last_rejection = ""
        self._grid: tuple[SurfaceCloud, BandGrid] | None = None
        self._fk_cache: dict[bytes, dict[str, Float]] = {}
        self._batch: BatchClosing | None = None
        self._closing = self._closing_joints()
        self._finger_links = [link for f in spec.fingers for link in f.links]
        self._moving = self._moving_links()
        self._reach_m = self._reach()
        self.seed_point_tcp = self._seed_point()

    def opposes(self, directions_world: Float, normals_world: Float) -> bool:
        """Whether contacts with pressing directions and outward surface normals (k, 3)
        oppose each other: the directions come within ``max_imbalance`` of balancing
        (:func:`imbalance`) and their friction cones balance (:func:`cone_imbalance`). The
        one test of both closings."""
        if imbalance(directions_world) > self.max_imbalance:
            return False
        if self.friction_mu is None:
            return True
        return cones_balance(normals_world, self.friction_mu)

    # -- set-up ------------------------------------------------------------------------------

    def _closing_joints(self) -> dict[str, NDArray[np.int64]]:
        """Per finger, the indices of its joints that the closing eigengrasp moves."""
        spec = self.spec
        index = {n: i for i, n in enumerate(spec.joint_names)}
        moving = np.abs(spec.eigengrasps[spec.close_eigengrasp]) > 0
        for i, j in enumerate(spec.joints):  # followers of a closing joint close too
            if j.mimic is not None and moving[index[j.mimic]]:
                moving[i] = True
        return {
            f.name: np.array([index[n] for n in f.joints if moving[index[n]]], dtype=np.int64)
            for f in spec.fingers
        }

    def _moving_links(self) -> set[str]:
        """Finger links whose pose changes along the closing eigengrasp."""
        spec = self.spec
        ci = spec.close_eigengrasp
        a = np.repeat(spec.open_amplitudes()[None], 2, axis=0)
        a[:, ci] = spec.amplitude_range[ci]
        poses = link_poses(spec, spec.posture(a))
        return {
            link
            for link in self._finger_links
            if not np.allclose(poses[link][0], poses[link][1], atol=1e-9)
        }

    def _reach(self) -> float:
        """Radius around the hand origin that the hand covers in any closing posture."""
        lo, hi = self.spec.amplitude_range[self.spec.close_eigengrasp]
        r = 0.0
        for frac in (0.0, 0.5, 1.0):
            a = self.spec.open_amplitudes()
            a[self.spec.close_eigengrasp] = lo + frac * (hi - lo)
            for pts in self._points_at(self.spec.posture(a)[None]).values():
                r = max(r, float(np.linalg.norm(pts, axis=-1).max()))
        return r + 0.01

    def _seed_point(self) -> Float:
        """The first finger's inner surface point nearest the approach axis, in the open hand
        (TCP frame): the sampler puts it against the seed."""
        spec = self.spec
        q = spec.posture(spec.open_amplitudes())[None]
        f = spec.fingers[0]
        poses = link_poses(spec, q)
        pts = np.concatenate(
            [
                transform_points(poses[link][0], self.geometry[link].dense_points)
                for link in f.contact_links
                if link in self.geometry
            ]
        )
        T_tcp_hand = invert(spec.T_hand_tcp)
        p = transform_points(T_tcp_hand, pts)
        side = np.sign(np.median(p[:, 1])) or 1.0
        inner = p[np.argmin(np.abs(p[:, 1]) + 10.0 * np.abs(p[:, 0]))]
        return np.array([0.0, side * abs(float(inner[1])), 0.0])

    def _poses(self, q: Float) -> dict[str, Float]:
        """:func:`link_poses`, remembered: every candidate tries the same pre-shapes and
        coarse closing steps, so most postures repeat."""
        key = q.tobytes()
        poses = self._fk_cache.get(key)
        if poses is None:
            if len(self._fk_cache) > 512:
                self._fk_cache.clear()
            poses = self._fk_cache[key] = link_poses(self.spec, q)
        return poses

    def _points_at(
        self, q: Float, links: Sequence[str] | None = None, T_base: Float | None = None
    ) -> dict[str, Float]:
        """Surface points of ``links`` (all with geometry) at postures ``q`` (B, D), in the
        hand frame, or in the frame ``T_base`` maps the hand frame to: ``{link: (B, M, 3)}``."""
        poses = self._poses(q)
        out = {}
        for link in links if links is not None else self.geometry:
            if link not in self.geometry:
                continue
            T = poses[link] if T_base is None else T_base @ poses[link]
            pts = self.geometry[link].points
            out[link] = np.einsum("bij,mj->bmi", T[:, :3, :3], pts) + T[:, None, :3, 3]
        return out

    # -- closing -----------------------------------------------------------------------------

    def close_many(
        self,
        cloud: SurfaceCloud,
        T_world_gripper: Float,
        support_z_m: float,
        like: Grasp | None = None,
    ) -> tuple[list[Grasp | None], list[str]]:
        """:meth:`close_on` for many poses (C, 4, 4) at once: the grasps (None where
        rejected) and the reasons ("" for a grasp). Same results, a fraction of the time
        (:mod:`eigengrasp_batch`)."""
        if self._batch is None:
            from taskgrasp_plugins.grippers.eigengrasp_batch import BatchClosing

            self._batch = BatchClosing(self)
        return self._batch.close_many(cloud, T_world_gripper, support_z_m, like)

    def close_on(
        self,
        cloud: SurfaceCloud,
        T_world_gripper: Float,
        support_z_m: float,
        like: Grasp | None = None,
    ) -> Grasp | None:
        """Close from the pre-shape at ``T_world_gripper``; None (with ``last_rejection``) if
        it collides, reaches below the support, or touches with fewer than two fingers.

        Per spread: one closing at the pose; if a finger stopped on the support, one more
        with the hand retreated along its approach (:func:`retreat_m`); if the pre-shapes
        went through the support, one more levelled (:func:`levelled`), and that one's
        retreat. The closing with the most contacts (then the straightest pressing) over all
        of them wins, the first on a tie. With ``like`` (a grasp of this hand), only the
        spread of that grasp is tried (:meth:`spreads_like`): the refinement's local search
        moves the pose and keeps the posture the seed's search chose."""
        spec = self.spec
        T_world_gripper = np.asarray(T_world_gripper, dtype=np.float64)
        T_world_hand = T_world_gripper @ invert(spec.T_hand_tcp)
        if self._grid is None or self._grid[0] is not cloud:
            self._grid = (cloud, BandGrid(cloud.points_world, self.contact_band_m))
        self._band = self._grid[1]
        self._support_z = support_z_m
        best: tuple[tuple[int, float], Grasp] | None = None
        reasons: list[str] = []
        spreads = self._spreads()
        for spread in (spreads[i] for i in self.spreads_like(like)):
            # The pose; then its retreat (a finger stopped on the support) or its levelled
            # pose (the pre-shape went through the support); then the levelled pose's retreat.
            attempts: list[tuple[Float, str]] = [(T_world_hand, "pose")]
            i = 0
            while i < len(attempts):
                T_h, kind = attempts[i]
                i += 1
                result, back, blocked = self._close_at(cloud, spread, T_h, support_z_m)
                if kind != "retreat" and back > 0:
                    attempts.append((retreated(T_h[None], np.array([back]))[0], "retreat"))
                if kind == "pose" and blocked and self.max_level_rad > 0:
                    T_l, ok = levelled(T_h[None], spec.T_hand_tcp, self.max_level_rad)
                    if ok[0]:
                        attempts.append((T_l[0], "level"))
                if isinstance(result, str):
                    reasons.append(result)
                    continue
                grasp = result
                # More contacts first, then fingers that press straight into the surface.
                press = -np.einsum(
                    "ij,ij->i", grasp.finger_directions_world, grasp.contact_normals_world
                )
                key = (len(grasp.contacts_world), float(press.mean()))
                if best is None or key > best[0]:
                    best = (key, grasp)
        if best is None:
            # The most telling reason: a collision or support hit before a missing contact.
            for reason in REASONS:
                if reason in reasons:
                    self.last_rejection = reason
                    break
            return None
        self.last_rejection = ""
        return best[1]

    def _close_at(
        self, cloud: SurfaceCloud, spread: Float, T_world_hand: Float, support_z_m: float
    ) -> tuple[Grasp | str, float, bool]:
        """One closing at hand pose ``T_world_hand``: the grasp or the reason, the retreat
        (m) that would lift a finger stopped on the support off it (0: none), and whether
        the pre-shapes went through the support."""
        p_hand = transform_points(invert(T_world_hand), cloud.points_world)
        near = np.flatnonzero(np.linalg.norm(p_hand, axis=1) <= self._reach_m)
        if len(near) < 2:
            return "no contact", 0.0, False
        pts, normals = p_hand[near], cloud.normals_world[near]
        self._tree: cKDTree | None = None  # built when a candidate gets to its contacts
        self._T_world_hand = T_world_hand
        result, back = self._close_once(spread, pts, normals, T_world_hand, support_z_m)
        return result, back, back < 0 and result == "support"

    def spreads_like(self, like: Grasp | None) -> list[int]:
        """Indices into the spreads (``spread_values``) to try: all of them, or with ``like``
        the one whose amplitudes of the other eigengrasps are those of ``like``'s pre-shape
        (all of them again when none is: a grasp of another hand or configuration)."""
        spreads = self._spreads()
        every = list(range(len(spreads)))
        if like is None or like.pregrasp_amplitudes is None or len(spreads) == 1:
            return every
        others = self._spread_eigengrasps()
        a = np.asarray(like.pregrasp_amplitudes, dtype=np.float64)
        if a.shape != (len(self.spec.eigengrasp_names),):
            return every
        for i, spread in enumerate(spreads):
            if np.array_equal(spread[others], a[others]):
                return [i]
        return every

    def _spread_eigengrasps(self) -> list[int]:
        """Indices of the eigengrasps other than the closing one (the spread's)."""
        spec = self.spec
        return [i for i in range(len(spec.eigengrasp_names)) if i != spec.close_eigengrasp]

    def _spreads(self) -> list[Float]:
        """Amplitude vectors of the pre-shapes to try (one per spread value)."""
        spec = self.spec
        base = spec.open_amplitudes()
        others = self._spread_eigengrasps()
        if not others:
            return [base]
        out = []
        for frac in self.spread_values:
            a = base.copy()
            for i in others:
                lo, hi = spec.amplitude_range[i]
                a[i] = lo + frac * (hi - lo)
            out.append(a)
        return out

    def _lowest_z(self, q: Float, T_world_hand: Float) -> float:
        """Lowest world z of the hand at posture ``q`` (1, D)."""
        return self._lowest_z_at(self._poses(q), T_world_hand)

    def _close_once(
        self,
        a0: Float,
        pts: Float,
        normals: Float,
        T_world_hand: Float,
        support_z_m: float,
    ) -> tuple[Grasp | str, float]:
        spec = self.spec
        ci = spec.close_eigengrasp
        lo, hi = spec.amplitude_range[ci]
        # The pre-shape: the most open one in ``preshape_values`` that is clear of the cloud
        # and of the support (a BarrettHand opened flat reaches 9 cm past its TCP).
        first = ""  # the most open pre-shape's reason tells most
        for frac in self.preshape_values:
            a0 = a0.copy()
            a0[ci] = lo + frac * (hi - lo)
            q0 = spec.posture(a0)
            reason = self._blocked(q0, pts, T_world_hand, support_z_m)
            if not reason:
                break
            first = first or reason
        else:
            return first, -1.0  # -1: no pre-shape (see _close_at)
        lo = float(a0[ci])
        steps = np.linspace(lo, hi, self.close_steps)
        fingers = spec.fingers
        # Coarse pass: every finger at every step, from one batched forward kinematics.
        a = np.repeat(a0[None], len(steps), axis=0)
        a[:, ci] = steps
        touch, _ = self._touching(spec.posture(a))  # (S, F)
        free = np.full(len(fingers), np.nan)
        hit = np.full(len(fingers), np.nan)
        for f in range(len(fingers)):
            k = np.flatnonzero(touch[:, f])
            if len(k):
                hit[f] = steps[k[0]]
                free[f] = steps[k[0] - 1] if k[0] > 0 else steps[0]
        touching = ~np.isnan(hit)
        # Bisection of every touching finger at once: their chains are independent, so one
        # joint vector holds each finger at its own amplitude.
        for _ in range(self.bisections):
            if not np.any(touching):
                break
            mid = np.where(touching, 0.5 * (free + hit), hi)
            t, _ = self._touching(self._mixed(a0, mid)[None])
            t = t[0]
            hit = np.where(touching & t, mid, hit)
            free = np.where(touching & ~t, mid, free)
        stop = np.where(touching, hit, hi)  # a finger that touches nothing closes fully
        q_final = self._mixed(a0, stop)
        _, nearest_link = self._touching(q_final[None])
        q_press = self._mixed(a0, np.minimum(hi, stop + 0.02 * (hi - lo)))
        # A finger that stopped touching no cloud point stopped on the support: a retreat
        # that lifts the fingers' sweep off the plane may let it reach the object.
        back = 0.0
        on_support = [touching[f] and nearest_link[0][f] is None for f in range(len(fingers))]
        if self.max_retreat_m > 0 and any(on_support):
            moving = [link for link in self.geometry if link in self._moving]
            poses = self._poses(spec.posture(a))
            stacked = np.stack([poses[link] for link in moving], axis=1)[None]  # (1, T, M, 4, 4)
            low = sweep_lowest_z(
                T_world_hand[None], stacked, [self.support_hulls[x] for x in moving]
            )
            back = float(
                retreat_m(
                    low,
                    T_world_hand[None, 2, 2],
                    support_z_m,
                    self.contact_band_m,
                    self.max_retreat_m,
                )[0]
            )
        contacts, contact_normals, directions, links, names = [], [], [], [], []
        for f, finger in enumerate(fingers):
            link = nearest_link[0][f]
            if not touching[f] or link is None or link not in finger.contact_links:
                continue  # no contact, or stopped by a link that cannot hold (a knuckle's back)
            contact = self._contact(link, q_final, q_press, pts, normals)
            if contact is None:
                continue
            c_hand, n_world, d_hand = contact
            contacts.append(transform_points(T_world_hand, c_hand[None])[0])
            contact_normals.append(n_world)
            directions.append(T_world_hand[:3, :3] @ d_hand)
            links.append(link)
            names.append(finger.name)
        if len(contacts) < 2:
            return "no contact", back
        if self._below_support(self._poses(q_final[None]), T_world_hand, support_z_m, final=True):
            return "support", back
        if not self.opposes(np.array(directions), np.array(contact_normals)):
            return "no opposition", back
        a_final = a0.copy()
        a_final[ci] = float(np.mean(stop[touching]))  # fingers stop at different amplitudes
        return Grasp(
            T_world_gripper=T_world_hand @ spec.T_hand_tcp,
            amplitudes=a_final,
            joint_positions=q_final,
            contacts_world=np.array(contacts),
            contact_normals_world=np.array(contact_normals),
            finger_directions_world=np.array(directions),
            contact_links=tuple(links),
            contact_fingers=tuple(names),
            pregrasp_amplitudes=a0,
            pregrasp_joint_positions=q0,
        ), back

    def _blocked(self, q0: Float, pts: Float, T_world_hand: Float, support_z_m: float) -> str:
        """Why the hand cannot start closing at posture ``q0``: ``support`` (below the
        support plane), ``collision`` (a link within the contact band of the cloud, or a
        cloud point inside the palm), or "" if it can."""
        poses0 = self._poses(q0[None])
        if self._below_support(poses0, T_world_hand, support_z_m, final=False):
            return "support"
        # A link that crosses the surface has surface points in the band: one lookup each.
        for link, geom in self.geometry.items():
            T = T_world_hand @ poses0[link][0]
            if np.any(self._band.touches(geom.points @ T[:3, :3].T + T[:3, 3])):
                return "collision"
        # Only the palm is big enough to swallow a thin part without crossing its surface.
        for link in self.spec.palm_links:
            geom = self.geometry.get(link)
            if geom is None:
                continue
            T = poses0[link][0]
            centre = T[:3, :3] @ geom.center + T[:3, 3]
            close = np.flatnonzero(np.linalg.norm(pts - centre, axis=1) <= geom.radius)
            if len(close) and np.any(
                geom.inside(transform_points(invert(T), pts[close]), -self.collision_margin_m)
            ):
                return "collision"
        return ""

    def _lowest_z_at(self, poses: dict[str, Float], T_world_hand: Float) -> float:
        """Lowest world z of the hand (its pieces' hull vertices) at link ``poses`` (1, ...)."""
        z = np.inf
        for link, geom in self.geometry.items():
            T = T_world_hand @ poses[link][0]
            z = min(z, float((geom.hull_vertices @ T[2, :3] + T[2, 3]).min()))
        return z

    def _below_support(
        self, poses: dict[str, Float], T_world_hand: Float, support_z_m: float, final: bool
    ) -> bool:
        """Whether the hand at link ``poses`` (1, ...) goes through the support plane.

        With ``fingers_stop_at_support``: at the pre-shape (``final`` False) every link
        stays ``contact_band_m`` above the plane (the hand approaches in it: a finger that
        drags along the table stops the approach short of the grasp); in the closed posture
        the palm and the links the closing does not move may not go below the plane, the
        moving finger links may go ``support_tolerance_m`` below it (they rest on it, stopped
        there by the closing, to within a bisection step). Without: no part of the hand may
        go below the plane."""
        if not self.fingers_stop_at_support:
            return self._lowest_z_at(poses, T_world_hand) < support_z_m
        for link, hull in self.support_hulls.items():
            T = T_world_hand @ poses[link][0]
            z = float(hull_lowest_z(T, hull))
            if z < support_z_m + self._support_allowance(link, final):
                return True
        return False

    def _support_allowance(self, link: str, final: bool) -> float:
        """How far above (+) or below (-) the support plane ``link`` must stay: see
        :meth:`_below_support`."""
        if not final:
            return self.contact_band_m
        return -2.0 * self.support_tolerance_m if link in self._moving else 0.0

    def _mixed(self, a0: Float, close: Float) -> Float:
        """One joint vector with finger f's closing joints at closing amplitude ``close[f]``
        (the other eigengrasps at ``a0``)."""
        spec = self.spec
        a = np.repeat(a0[None], len(close), axis=0)
        a[:, spec.close_eigengrasp] = close
        per_finger = spec.posture(a)  # (F, D)
        q = spec.posture(a0).copy()
        for f, finger in enumerate(spec.fingers):
            joints = self._closing[finger.name]
            q[joints] = per_finger[f, joints]
        return spec.follow_mimics(q)

    def _touching(self, q: Float) -> tuple[NDArray[np.bool_], list[list[str | None]]]:
        """For postures ``q`` (B, D): whether each finger (B, F) has a link within the band of
        the cloud, and which of its links comes nearest."""
        spec = self.spec
        b = len(q)
        # Links the closing does not move (a knuckle on the spread joint) are tested once:
        # every row of ``q`` shares its spread.
        moving = [link for link in self._finger_links if link in self._moving]
        static = [link for link in self._finger_links if link not in self._moving]
        dist: dict[str, Float] = {}
        for rows, links in ((q, moving), (q[:1], static)):
            if not links:
                continue
            for link, p in self._points_at(rows, links, self._T_world_hand).items():
                hits = self._band.touches(p)  # (B or 1, M)
                # -(points in the band) where the link touches, inf elsewhere: the nearest
                # link of a finger is the touching one with the most points in the band.
                d = np.where(hits.any(axis=1), -hits.sum(axis=1), np.inf)
                dist[link] = np.broadcast_to(d, (b,)) if len(d) == 1 else d
        touch = np.zeros((b, len(spec.fingers)), dtype=bool)
        nearest: list[list[str | None]] = [[None] * len(spec.fingers) for _ in range(b)]
        for f, finger in enumerate(spec.fingers):
            if self.fingers_stop_at_support:
                # The support plane stops a finger as the cloud does (within the band).
                poses = self._poses(q)
                for link in finger.links:
                    if link in self._moving and link in self.geometry:
                        T = self._T_world_hand @ poses[link]
                        low = hull_lowest_z(T, self.support_hulls[link])
                        touch[:, f] |= low < self._support_z + self.contact_band_m
            links = [link for link in finger.links if link in dist]
            if not links:
                continue
            d = np.stack([dist[link] for link in links], axis=1)  # (B, L)
            touch[:, f] |= np.isfinite(d.min(axis=1))
            best = d.argmin(axis=1)
            for i in range(b):
                if np.isfinite(d[i, best[i]]):
                    nearest[i][f] = links[best[i]]
        return touch, nearest

    def _contact(
        self, link: str, q: Float, q_press: Float, pts: Float, normals: Float
    ) -> tuple[Float, Float, Float] | None:
        """Contact of ``link`` at posture ``q``: the mean of the cloud points within the band
        (hand frame), their median normal (world) and the link's pressing direction (hand
        frame: the motion of its touching points from ``q`` to ``q_press``)."""
        p = self._points_at(q[None], [link])[link][0]
        if self._tree is None:
            self._tree = cKDTree(pts)
        near = self._tree.query_ball_point(p, self.contact_band_m * 1.5)
        touching = np.flatnonzero([len(n) > 0 for n in near])
        if len(touching) == 0:
            return None
        cloud_idx = np.unique(
            np.concatenate([np.asarray(near[i], dtype=np.int64) for i in touching])
        )
        c = pts[cloud_idx].mean(axis=0)
        n = column_median(normals[cloud_idx])
        n_norm = np.linalg.norm(n)
        if n_norm < 1e-9:
            return None
        p2 = self._points_at(q_press[None], [link])[link][0]
        motion = (p2[touching] - p[touching]).mean(axis=0)
        m_norm = np.linalg.norm(motion)
        if m_norm < 1e-9:  # at the end of its range: the finger presses toward the contact
            motion = c - p[touching].mean(axis=0)
            m_norm = np.linalg.norm(motion)
            if m_norm < 1e-9:
                return None
        return c, n / n_norm, motion / m_norm


@hookimpl
def taskgrasp_register_grippers() -> dict[str, type]:
    """Any hand from its description file, as ``gripper: {name: eigengrasp}``."""
    return {"eigengrasp": EigengraspHand}
