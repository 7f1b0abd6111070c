"""Solid modelling helpers shared by the object generators.

Every generator builds an object from labelled, closed part solids (manifold3d ``Manifold``),
each with a material and its own convex collision pieces. :func:`assemble` then

1. unions the parts into one watertight render mesh (manifold3d booleans keep the output
   2-manifold with counter-clockwise, outward-facing triangles) and labels every output
   triangle with the part whose input surface it came from (manifold3d tracks the original
   solid of every triangle through booleans, so labels are exact, not nearest-neighbour
   guesses);
2. integrates mass, centre of mass and inertia from the part densities, after making the
   parts disjoint (a part overlapped by an earlier one loses the overlap, so nothing is
   counted twice);
3. finds the natural resting pose: the stable facet of the convex hull closest to the
   generator's "down" direction, rotated onto the plane z = 0, and re-centres the object so
   the footprint's bounding-box centre is at x = y = 0. With identity rotation and its lowest
   point at z = 0 the object therefore rests as built (cups upright, tools lying flat).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.types import ObjectModel

Float = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# Materials
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """Bulk density and sliding friction of a material.

    Densities from engineering tables (e.g. engineeringtoolbox.com); friction coefficients are
    typical dry sliding values against hard plastic/rubber finger pads.
    """

    name: str
    density_kg_m3: float
    friction: float


MATERIALS: Mapping[str, Material] = {
    m.name: m
    for m in (
        Material("steel", 7850.0, 0.40),
        Material("wood", 700.0, 0.55),  # beech/ash handles, 650-750 kg/m^3
        Material("plastic", 1200.0, 0.45),  # cellulose acetate / PP handles
        Material("rubber", 1100.0, 0.90),  # TPE grip overmould
        Material("ceramic", 2400.0, 0.50),  # stoneware, glazed
        Material("bristle", 450.0, 0.70),  # nylon fibres (1140) at ~40 % packing
        Material("polypropylene", 905.0, 0.40),  # dustpans
        Material("stainless", 7900.0, 0.35),  # cutlery
    )
}


# --------------------------------------------------------------------------------------------
# Primitives
# --------------------------------------------------------------------------------------------


def _manifold_from_arrays(V: Float, F: NDArray[np.int64]) -> m3d.Manifold:
    """Closed triangle mesh -> Manifold, flipping the faces if they point inward."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if signed_volume(V, F) < 0:
        F = F[:, ::-1]
    mesh = m3d.Mesh64(
        vert_properties=np.ascontiguousarray(V), tri_verts=np.ascontiguousarray(F, np.uint32)
    )
    man = m3d.Manifold(mesh)
    if man.status() != m3d.Error.NoError or man.is_empty():
        raise ConfigError(f"internal: primitive mesh is not a closed manifold ({man.status()})")
    return man


def sweep(
    path: ArrayLike,
    sections: ArrayLike | Sequence[ArrayLike],
    side: ArrayLike = (0.0, 1.0, 0.0),
) -> m3d.Manifold:
    """Closed solid swept along a polyline, with planar end caps.

    Args:
        path: (n, 3) centreline stations, metres.
        sections: one (m, 2) polygon used at every station, or n polygons (same m), in local
            coordinates (a, b) = along ``side`` and along ``tangent x side``.
        side: a direction perpendicular to the path's plane (for planar paths); projected
            orthogonal to the tangent at every station.

    Handles, shafts, loops and bodies of revolution (a straight path with circles of varying
    radius) all come from this one builder, so their meshes share one construction.
    """
    ring = sweep_rings(path, sections, side)
    n, m = ring.shape[:2]
    V = np.concatenate([ring.reshape(-1, 3), ring[0].mean(0)[None], ring[-1].mean(0)[None]])
    faces = []
    idx = np.arange(n * m).reshape(n, m)
    for i in range(n - 1):
        a, b = idx[i], idx[i + 1]
        a1, b1 = np.roll(a, -1), np.roll(b, -1)
        faces.append(np.stack([a, a1, b1], 1))
        faces.append(np.stack([a, b1, b], 1))
    c0, c1 = n * m, n * m + 1
    faces.append(np.stack([np.full(m, c0), np.roll(idx[0], -1), idx[0]], 1))
    faces.append(np.stack([np.full(m, c1), idx[-1], np.roll(idx[-1], -1)], 1))
    return _manifold_from_arrays(V, np.concatenate(faces))


def sweep_rings(
    path: ArrayLike,
    sections: ArrayLike | Sequence[ArrayLike],
    side: ArrayLike = (0.0, 1.0, 0.0),
) -> Float:
    """(n, m, 3) section polygons placed along ``path`` (the vertices :func:`sweep` uses).

    Collision pieces of curved parts are hulls of consecutive rings.
    """
    P = np.asarray(path, dtype=np.float64)
    n = len(P)
    S = np.asarray(sections, dtype=np.float64)
    if S.ndim == 2:
        S = np.repeat(S[None], n, axis=0)
    T = np.gradient(P, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    s = np.asarray(side, dtype=np.float64)
    E1 = s[None] - (T @ s)[:, None] * T
    E1 /= np.linalg.norm(E1, axis=1, keepdims=True)
    E2 = np.cross(T, E1)
    return P[:, None, :] + S[:, :, 0:1] * E1[:, None, :] + S[:, :, 1:2] * E2[:, None, :]


def segment_hulls(rings: Float, pieces: int) -> list[Float]:
    """Split swept rings (n, m, 3) into ``pieces`` convex collision pieces along the path."""
    n = len(rings)
    cuts = np.unique(np.linspace(0, n - 1, pieces + 1).round().astype(int))
    return [rings[a : b + 1].reshape(-1, 3) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def circle(radius_m: float, segments: int = 24, phase_rad: float | None = None) -> Float:
    """CCW polygon approximating a circle; by default a flat edge faces -b (resting side)."""
    ph = -np.pi / 2 + np.pi / segments if phase_rad is None else phase_rad
    t = ph + 2 * np.pi * np.arange(segments) / segments
    return radius_m * np.stack([np.cos(t), np.sin(t)], 1)


def ellipse(a_m: float, b_m: float, segments: int = 24) -> Float:
    """CCW ellipse with semi-axes ``a_m`` (along side) and ``b_m``, flat edge facing -b."""
    c = circle(1.0, segments)
    return c * np.array([a_m, b_m])


def superellipse(a_m: float, b_m: float, exponent: float, segments: int = 32) -> Float:
    """CCW superellipse |x/a|^p + |y/b|^p = 1: p=2 ellipse, larger p = rounded rectangle."""
    t = -np.pi / 2 + np.pi / segments + 2 * np.pi * np.arange(segments) / segments
    c, s = np.cos(t), np.sin(t)
    e = 2.0 / exponent
    return np.stack([a_m * np.sign(c) * np.abs(c) ** e, b_m * np.sign(s) * np.abs(s) ** e], 1)


def lathe(
    profile_xr: ArrayLike, segments: int = 24, axis: str = "x", section: ArrayLike | None = None
) -> m3d.Manifold:
    """Body of revolution (or of a scaled ``section``) along the x or z axis.

    ``profile_xr`` is (n, 2): position along the axis and radius, metres; radii must be > 0
    (ends are closed by flat caps). ``section`` is a unit polygon scaled by the radius
    (default: a circle), so fluted or hexagonal handles reuse the same profile.
    """
    pr = np.asarray(profile_xr, dtype=np.float64)
    unit = circle(1.0, segments) if section is None else np.asarray(section, dtype=np.float64)
    sections = pr[:, 1, None, None] * unit[None]
    if axis == "x":
        path = np.stack([pr[:, 0], np.zeros(len(pr)), np.zeros(len(pr))], 1)
        return sweep(path, sections, side=(0.0, 1.0, 0.0))
    path = np.stack([np.zeros(len(pr)), np.zeros(len(pr)), pr[:, 0]], 1)
    return sweep(path, sections, side=(1.0, 0.0, 0.0))


def box(size_m: ArrayLike, center_m: ArrayLike = (0.0, 0.0, 0.0)) -> m3d.Manifold:
    """Axis-aligned box of full extents ``size_m`` centred at ``center_m``."""
    return m3d.Manifold.cube(list(map(float, size_m)), True).translate(list(map(float, center_m)))


def rounded_box(
    size_m: ArrayLike, radius_m: float, center_m: ArrayLike = (0.0, 0.0, 0.0), segments: int = 8
) -> m3d.Manifold:
    """Box with rounded edges and corners: the hull of eight corner spheres."""
    h = np.asarray(size_m, dtype=np.float64) / 2 - radius_m
    sph = m3d.Manifold.sphere(radius_m, segments)
    corners = [
        sph.translate([sx * h[0], sy * h[1], sz * h[2]])
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    return m3d.Manifold.batch_hull(corners).translate(list(map(float, center_m)))


def hull_of(points: ArrayLike) -> m3d.Manifold:
    """Convex hull of points as a solid."""
    return m3d.Manifold.hull_points(np.ascontiguousarray(points, dtype=np.float64).tolist())


def vertices_of(man: m3d.Manifold) -> Float:
    """Vertex positions of a Manifold, (n, 3) float64."""
    return np.asarray(man.to_mesh64().vert_properties, dtype=np.float64)[:, :3].copy()


def arrays_of(man: m3d.Manifold) -> tuple[Float, NDArray[np.int64]]:
    """(vertices, faces) of a Manifold."""
    mesh = man.to_mesh64()
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy()
    F = np.asarray(mesh.tri_verts, dtype=np.int64).copy()
    return V, F


# --------------------------------------------------------------------------------------------
# Mass properties
# --------------------------------------------------------------------------------------------


def signed_volume(V: ArrayLike, F: ArrayLike) -> float:
    """Signed volume of a closed triangle mesh (positive for outward faces)."""
    V = np.asarray(V, dtype=np.float64)
    tri = V[np.asarray(F)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def mesh_moments(V: ArrayLike, F: ArrayLike) -> tuple[float, Float, Float]:
    """Volume, first moment (3,) and second moment ``integral x x^T dV`` (3, 3) of a mesh.

    Sums the signed tetrahedra (origin, a, b, c); for a tetrahedron with one vertex at the
    origin, ``integral x x^T dV = vol/20 (sum v v^T + (sum v)(sum v)^T)``.
    """
    tri = np.asarray(V, dtype=np.float64)[np.asarray(F)]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    s = a + b + c
    first = (vol[:, None] * s).sum(0) / 4.0
    outer = (
        np.einsum("ni,nj->nij", a, a)
        + np.einsum("ni,nj->nij", b, b)
        + np.einsum("ni,nj->nij", c, c)
        + np.einsum("ni,nj->nij", s, s)
    )
    second = (vol[:, None, None] * outer).sum(0) / 20.0
    return float(vol.sum()), first, second


def mass_properties(
    pieces: Sequence[tuple[Float, NDArray[np.int64], float]],
) -> tuple[float, Float, Float]:
    """Total mass, COM and inertia about the COM of disjoint (V, F, density) pieces."""
    mass = 0.0
    first = np.zeros(3)
    second = np.zeros((3, 3))
    for V, F, rho in pieces:
        vol, f1, s2 = mesh_moments(V, F)
        mass += rho * vol
        first += rho * f1
        second += rho * s2
    com = first / mass
    second_c = second - mass * np.outer(com, com)
    inertia = np.trace(second_c) * np.eye(3) - second_c
    return mass, com, 0.5 * (inertia + inertia.T)


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


@dataclass
class PartSolid:
    """One labelled solid of an object.

    Attributes:
        part: part label of its surface triangles (a name in the class's part list).
        solid: closed manifold, metres, in the generator's build frame.
        material: key of :data:`MATERIALS`.
        hulls: convex collision pieces (vertex arrays) that approximate this solid; empty
            means "the convex hull of the solid".
    """

    part: str
    solid: m3d.Manifold
    material: str
    hulls: list[Float] = field(default_factory=list)


def _rest_rotation(V: Float, com: Float, down: Float, max_tilt_deg: float) -> Float:
    """Rotation that puts the stable hull facet nearest to ``down`` onto the plane z = const.

    A facet is stable if the COM projects inside its support polygon (1 mm margin, or 20 %
    of its size). Among stable facets whose outward normal is within ``max_tilt_deg`` of
    ``down``, the one closest to ``down`` wins.
    """
    hull = ConvexHull(V)
    eq = hull.equations  # n . x + d = 0, n outward
    normals, offsets = eq[:, :3], eq[:, 3]
    # group coplanar triangles
    key = np.round(np.concatenate([normals * 1e3, offsets[:, None] * 1e4], 1)).astype(np.int64)
    _, group = np.unique(key, axis=0, return_inverse=True)
    best: tuple[float, Float] | None = None
    d = down / np.linalg.norm(down)
    for g in np.unique(group):
        rows = np.flatnonzero(group.ravel() == g)
        n = normals[rows].mean(0)
        n /= np.linalg.norm(n)
        ang = float(np.degrees(np.arccos(np.clip(n @ d, -1, 1))))
        if ang > max_tilt_deg:
            continue
        # support polygon: every hull vertex within 0.3 mm of the plane (a tessellated curved
        # surface touches the plane at several nearly coplanar facets)
        off = offsets[rows].mean()
        hv = V[hull.vertices]
        pts = hv[hv @ n + off > -3e-4]
        # 2D frame in the facet plane
        u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        p2 = np.stack([pts @ u, pts @ w], 1)
        c2 = np.array([com @ u, com @ w])
        if not _inside_polygon(p2, c2):
            continue
        if best is None or ang < best[0]:
            best = (ang, n)
    if best is None:
        raise ConfigError(
            "internal: no stable resting facet near the requested down direction; the "
            "parameters give an object that cannot lie as intended"
        )
    return _rotation_between(best[1], np.array([0.0, 0.0, -1.0]))


def _inside_polygon(points2: Float, c2: Float) -> bool:
    """Is ``c2`` inside the 2D convex hull of ``points2`` with a small margin?"""
    if len(points2) < 3:
        return False
    try:
        h = ConvexHull(points2)
    except Exception:  # degenerate (collinear) facet: a line contact is not stable
        return False
    size = np.ptp(points2, axis=0).min()
    margin = min(1e-3, 0.2 * size)
    return bool(np.all(h.equations[:, :2] @ c2 + h.equations[:, 2] <= -margin))


def _rotation_between(a: Float, b: Float) -> Float:
    """Smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


Relabel = Callable[[Float, NDArray[np.int64], NDArray[np.int64]], NDArray[np.int64]]


def assemble(
    *,
    class_name: str,
    instance: str,
    parts: Sequence[PartSolid],
    part_names: Sequence[str],
    part_rgba: Mapping[str, Sequence[float]],
    keypoints: Mapping[str, ArrayLike],
    keypoint_names: Sequence[str],
    keypoint_links: Sequence[tuple[int, int]],
    down: ArrayLike = (0.0, 0.0, -1.0),
    max_tilt_deg: float = 45.0,
    relabel: Relabel | None = None,
    recenter_xy: bool = True,
) -> ObjectModel:
    """Union labelled parts into an :class:`ObjectModel` in its resting pose (module doc).

    Args:
        relabel: optional ``(vertices, faces, labels) -> labels`` applied to the union's
            triangle labels (indices into ``part_names``) in the build frame, for parts that
            are regions of one solid (a cup's rim is the top band of its body).
        recenter_xy: put the footprint's bounding-box centre at x = y = 0 (False keeps the
            build frame's x, y, e.g. a cup's axis).
    """
    names = tuple(part_names)
    ids: dict[int, int] = {}
    solids = []
    for p in parts:
        s = p.solid.as_original()
        ids[s.original_id()] = names.index(p.part)
        solids.append(s)
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)
    mesh = union.to_mesh64()
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy()
    F = np.asarray(mesh.tri_verts, dtype=np.int64).copy()
    labels = np.empty(len(F), dtype=np.int64)
    run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3
    for k, oid in enumerate(np.asarray(mesh.run_original_id)):
        labels[run_index[k] : run_index[k + 1]] = ids[int(oid)]
    if relabel is not None:
        labels = relabel(V, F, labels)

    # mass: make parts disjoint in list order
    pieces = []
    covered: m3d.Manifold | None = None
    for p, s in zip(parts, solids, strict=True):
        excl = s if covered is None else s - covered
        covered = s if covered is None else covered + s
        if excl.is_empty():
            continue
        pv, pf = arrays_of(excl)
        pieces.append((pv, pf, MATERIALS[p.material].density_kg_m3))
    mass, com, inertia = mass_properties(pieces)

    hulls: list[Float] = []
    friction: list[float] = []
    for p in parts:
        for h in p.hulls or [vertices_of(p.solid)]:
            hulls.append(_hull_vertices(h))
            friction.append(MATERIALS[p.material].friction)

    R = _rest_rotation(V, com, np.asarray(down, dtype=np.float64), max_tilt_deg)
    Vr = V @ R.T
    t = np.array(
        [
            -(Vr[:, 0].min() + Vr[:, 0].max()) / 2 if recenter_xy else 0.0,
            -(Vr[:, 1].min() + Vr[:, 1].max()) / 2 if recenter_xy else 0.0,
            -Vr[:, 2].min(),
        ]
    )

    def tf(x: ArrayLike) -> Float:
        return np.asarray(x, dtype=np.float64) @ R.T + t

    kp = np.array([tf(np.asarray(keypoints[k], dtype=np.float64)) for k in keypoint_names])
    return ObjectModel(
        class_name=class_name,
        instance=instance,
        vertices_obj=tf(V),
        faces=F,
        part_names=names,
        face_parts=labels,
        keypoint_names=tuple(keypoint_names),
        keypoints_obj=kp.reshape(-1, 3),
        keypoint_links=tuple(tuple(map(int, link)) for link in keypoint_links),  # type: ignore[misc]
        collision_hulls=tuple(tf(h) for h in hulls),
        hull_friction=np.array(friction),
        mass_kg=float(mass),
        com_obj=tf(com),
        inertia_obj=R @ inertia @ R.T,
        part_rgba=np.array([part_rgba[n] for n in names], dtype=np.float64),
    )


def _hull_vertices(points: ArrayLike) -> Float:
    """Keep only the vertices of the convex hull (smaller collision meshes)."""
    P = np.asarray(points, dtype=np.float64)
    h = ConvexHull(P)
    return P[h.vertices].copy()


def scaled(model: ObjectModel, scale: float) -> ObjectModel:
    """Uniformly scaled copy: lengths x s, mass x s^3 (same densities), inertia x s^5.

    The scale is about the origin, so a resting object stays resting on z = 0.
    """
    if scale == 1.0:
        return model
    s = float(scale)
    return ObjectModel(
        class_name=model.class_name,
        instance=model.instance,
        vertices_obj=model.vertices_obj * s,
        faces=model.faces,
        part_names=model.part_names,
        face_parts=model.face_parts,
        keypoint_names=model.keypoint_names,
        keypoints_obj=model.keypoints_obj * s,
        keypoint_links=model.keypoint_links,
        collision_hulls=tuple(h * s for h in model.collision_hulls),
        hull_friction=model.hull_friction,
        mass_kg=model.mass_kg * s**3,
        com_obj=model.com_obj * s,
        inertia_obj=model.inertia_obj * s**5,
        part_rgba=model.part_rgba,
    )
