"""Reading users' mesh files (through trimesh) and repairing them into watertight solids.

Formats: STL (binary and ASCII), PLY, OBJ (with ``o``/``g`` groups and ``usemtl`` materials;
the ``.mtl`` file must lie beside it for material names), GLB and GLTF (nodes, meshes and
materials; node transforms are applied). Every failure raises
:class:`~taskgrasp_core.errors.ConfigError` naming the file and what is wrong, because the
file is a setting the user gave.

Face order is kept: the triangles of a file are numbered in the order the file lists them
(for a file with several groups or nodes: group after group, in the file's order), so label
files can refer to them; :func:`repair_mesh` reports for every output triangle the input
triangle it came from (``face_source``).

Repair (:func:`repair_mesh`) is done by libraries, not here: trimesh (components, winding,
fans over holes) and manifold3d (uniting overlapping bodies); a mesh they cannot close comes
back marked open, and :func:`read_solid` (or a spec's ``mesh_spec.load``) lets a convex
stand-in carry its mass and collision, with a warning.
"""

from __future__ import annotations

import hashlib
import json
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError

Float = NDArray[np.float64]
Int = NDArray[np.int64]

FORMATS = {
    ".stl": "stl",
    ".ply": "ply",
    ".obj": "obj",
    ".glb": "glb",
    ".gltf": "gltf",
}
MERGE_TOL = 1e-7  # vertices closer than this (mesh units) are one vertex


@dataclass(frozen=True)
class MeshGroup:
    """One named piece of a mesh file: an OBJ group/object, a GLB node/mesh.

    Attributes:
        names: every name the piece answers to (group or node name, mesh name, material
            name), in that order.
        faces: (n,) int64 indices of its triangles in the file's triangle order.
    """

    names: tuple[str, ...]
    faces: Int


@dataclass(frozen=True)
class RawMesh:
    """Triangles of a mesh file, in file order and file units.

    Attributes:
        path: the file read.
        vertices: (V, 3) float64, the file's units and axes.
        faces: (F, 3) int64 vertex indices.
        groups: the named pieces (one unnamed group for STL and PLY).
    """

    path: Path
    vertices: Float
    faces: Int
    groups: tuple[MeshGroup, ...]


def _fail(path: Path, what: str) -> ConfigError:
    return ConfigError(f"mesh file {path}: {what}")


def mesh_format(path: Path) -> str:
    """The format name of ``path`` from its suffix; ConfigError listing the supported ones."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise _fail(path, f"unsupported format {path.suffix!r}; supported: {sorted(FORMATS)}")
    return fmt


def read_mesh(path: str | Path) -> RawMesh:
    """Read a triangle mesh file (module doc) into one :class:`RawMesh`.

    Raises:
        ConfigError: the file is missing, of an unsupported format, unreadable, or holds no
            triangles (a point cloud, an empty scene).
    """
    path = Path(path)
    fmt = mesh_format(path)
    if not path.is_file():
        raise _fail(path, "file not found")
    import trimesh

    kwargs: dict[str, object] = {"process": False, "force": "scene"}
    if fmt == "obj":
        kwargs.update(split_objects=True, split_groups=True, maintain_order=True)
    try:
        with warnings.catch_warnings():
            # trimesh's texture code warns on NaN UVs (pybullet_data's OBJs): not geometry
            warnings.simplefilter("ignore", RuntimeWarning)
            scene = trimesh.load(str(path), file_type=fmt, **kwargs)
    except Exception as exc:  # trimesh raises anything from struct.error to KeyError
        raise _fail(path, f"cannot be read as {fmt.upper()}: {type(exc).__name__}: {exc}") from exc
    verts: list[Float] = []
    faces: list[Int] = []
    groups: list[MeshGroup] = []
    n_v = n_f = 0
    for node in scene.graph.nodes_geometry:
        T_file_node, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        V = np.asarray(geom.vertices, dtype=np.float64)
        V = V @ np.asarray(T_file_node)[:3, :3].T + np.asarray(T_file_node)[:3, 3]
        F = np.asarray(geom.faces, dtype=np.int64)
        names = [str(node), str(geom_name)]
        material = getattr(getattr(geom, "visual", None), "material", None)
        if material is not None and getattr(material, "name", None):
            names.append(str(material.name))
        if fmt == "obj" and "_" in str(geom_name):
            # trimesh names a split OBJ piece "<group>_<material>"; answer to both halves
            names.extend(str(geom_name).split("_", 1))
        groups.append(MeshGroup(tuple(dict.fromkeys(names)), np.arange(n_f, n_f + len(F))))
        verts.append(V)
        faces.append(F + n_v)
        n_v += len(V)
        n_f += len(F)
    if n_f == 0:
        raise _fail(path, "holds no triangles (a point cloud or an empty scene?)")
    V = np.concatenate(verts)
    if not np.all(np.isfinite(V)):
        raise _fail(path, "has non-finite vertex coordinates")
    return RawMesh(path, V, np.concatenate(faces), tuple(groups))


def referenced_files(path: Path) -> list[Path]:
    """The main file and the side files it names (OBJ ``mtllib``, GLTF buffers and images)."""
    out = [path]
    try:
        if path.suffix.lower() == ".obj":
            for m in re.finditer(rb"^mtllib\s+(.+?)\s*$", path.read_bytes(), re.MULTILINE):
                out.append(path.parent / m.group(1).decode("utf-8", "replace"))
        elif path.suffix.lower() == ".gltf":
            doc = json.loads(path.read_text())
            for item in [*doc.get("buffers", []), *doc.get("images", [])]:
                uri = item.get("uri", "")
                if uri and not uri.startswith("data:"):
                    out.append(path.parent / uri)
    except (OSError, ValueError, AttributeError):
        pass  # unreadable side files are reported by read_mesh; the hash covers what exists
    return [p for p in out if p.is_file()]


def file_digest(path: Path) -> str:
    """sha256 of a mesh file and the side files it references (:func:`referenced_files`)."""
    h = hashlib.sha256()
    for p in referenced_files(path):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# Repair
# --------------------------------------------------------------------------------------------
#
# Libraries, each for what it does well (benchmarks/bench_mesh_repair.py measures them on the
# corpus of tests/data/corpus; docs/objects.md, "Mesh repair", has the table): trimesh splits
# the mesh into pieces joined through 2-manifold edges (a fin or a second body glued along an
# edge falls off), makes a piece's winding consistent and fans its holes, without touching
# its triangles; manifold3d unites closed pieces that overlap, so a CAD export of separate
# bodies gets the volume of the solid, not the sum of the bodies. The code here only hands
# each piece to them and keeps ``face_source``. (pymeshfix closes one corpus file more but is
# GPL-3, and on a whole mesh cuts overlapping bodies away; the docs give the numbers.)

STRAY_AREA_FRACTION = 0.01  # an open component with less of the surface than this is debris


@dataclass(frozen=True)
class RepairedMesh:
    """A triangle mesh after repair; a closed, outward-facing solid when ``closed``.

    Attributes:
        vertices: (V, 3) float64, units of the input.
        faces: (F, 3) int64, counter-clockwise seen from outside.
        face_source: (F,) int64 index of the input triangle each triangle came from; a
            triangle added to close a hole takes the input triangle nearest to it (centroid
            to centroid), a triangle a boolean split keeps its input triangle's index.
        note: what the repair did, ``""`` when the input was already watertight.
        closed: whether every edge has exactly two triangles wound opposite ways and the
            enclosed volume is positive. When not, ``vertices``/``faces`` are the cleaned
            input (its closed components repaired) and ``defects`` says what is left.
        defects: what keeps the mesh from being a solid, a phrase for an error message
            (``"cannot be closed: ..."``, ``"encloses no volume ..."``; ``""`` when closed).
    """

    vertices: Float
    faces: Int
    face_source: Int
    note: str
    closed: bool = True
    defects: str = ""


def _edge_problems(F: Int) -> tuple[int, int]:
    """(boundary half-edges, half-edges used twice) of a triangle list."""
    if len(F) == 0:
        return 0, 0
    he = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = int(F.max()) + 1
    code = he[:, 0] * n + he[:, 1]
    twin = he[:, 1] * n + he[:, 0]
    uniq, counts = np.unique(code, return_counts=True)
    dup = int((counts > 1).sum())
    open_ = int((~np.isin(twin, uniq)).sum())
    return open_, dup


def _is_closed(F: Int) -> bool:
    return len(F) >= 4 and _edge_problems(F) == (0, 0)


def _signed_volume(V: Float, F: Int) -> float:
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _area(V: Float, F: Int) -> float:
    tri = V[F]
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                      axis=1).sum())  # fmt: skip


def _clean(V: Float, F: Int) -> tuple[Float, Int, Int, int, int]:
    """Merge vertices closer than MERGE_TOL, drop degenerate triangles and triangles that
    repeat another's corners (either winding): (V, F, source index, merged, dropped)."""
    key = np.round(V / MERGE_TOL).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    merged = len(V) - len(first)
    V = V[first]
    F = inv.ravel()[F]
    src = np.arange(len(F))
    ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    F, src = F[ok], src[ok]
    _, keep = np.unique(np.sort(F, axis=1), axis=0, return_index=True)
    keep = np.sort(keep)
    dropped = int((~ok).sum()) + (len(F) - len(keep))
    return V, F[keep], src[keep], merged, dropped


def _components(F: Int) -> list[Int]:
    """Triangle indices of each component connected through 2-manifold edges (trimesh's
    face adjacency pairs two triangles only across an edge that no third one shares):
    triangles touching only at a vertex, or only along an edge that three or more share (a
    stray fin, two bodies glued along an edge), fall apart, so each piece is closed or
    filled on its own."""
    import trimesh

    labels = trimesh.graph.connected_component_labels(
        trimesh.graph.face_adjacency(F), node_count=len(F)
    )
    order = np.argsort(labels, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)


def _fix_winding(V: Float, F: Int) -> Int:
    """trimesh's consistent winding (breadth-first over shared edges); triangles are kept."""
    import trimesh

    tm = trimesh.Trimesh(V, F, process=False)
    trimesh.repair.fix_winding(tm)
    return np.asarray(tm.faces, dtype=np.int64)


def _fill_fans(V: Float, F: Int) -> tuple[Float, Int]:
    """trimesh's hole filling: a fan of triangles over each boundary loop, the input's
    triangles kept as they are."""
    import trimesh

    tm = trimesh.Trimesh(V, F, process=False)
    trimesh.repair.fill_holes(tm, use_fan=True)
    return np.asarray(tm.vertices, np.float64), np.asarray(tm.faces, np.int64)


def _track(V_in: Float, F_in: Int, src_in: Int, V_out: Float, F_out: Int) -> tuple[Float, Int, int]:
    """Map a rebuilt component back onto its input, whatever order the library returned it
    in: an output vertex within 1e-5 of the size of an input vertex is put back on it (a
    library that nudges vertices leaves the triangles it did not change exactly as the file
    has them); an output triangle on three such vertices that an input triangle also uses
    takes that triangle's source, any other (a hole's fill) the source of the input triangle
    nearest to it (centroids). Returns the vertices, the sources and how many were new."""
    from scipy.spatial import cKDTree

    tol = 1e-5 * max(float(np.ptp(V_in, axis=0).max()), 1e-300)
    d, j = cKDTree(V_in).query(V_out)
    match = d <= tol
    # one input vertex for one output vertex only: snapping two onto one would fold triangles
    match &= np.bincount(j[match], minlength=len(V_in))[j] == 1
    V_out = V_out.copy()
    V_out[match] = V_in[j[match]]
    n_in = len(V_in)
    ids = np.where(match, j, n_in + np.arange(len(V_out)))
    n = n_in + len(V_out)

    def code(tri_ids: Int) -> Int:
        t = np.sort(tri_ids, axis=1)
        return (t[:, 0] * n + t[:, 1]) * n + t[:, 2]

    c_in = code(F_in)
    c_out = code(ids[F_out])
    order = np.argsort(c_in)
    pos = np.clip(np.searchsorted(c_in[order], c_out), 0, len(order) - 1)
    hit = c_in[order][pos] == c_out
    out = np.empty(len(F_out), dtype=np.int64)
    out[hit] = src_in[order][pos[hit]]
    if (~hit).any():
        _, near = cKDTree(V_in[F_in].mean(1)).query(V_out[F_out[~hit]].mean(1))
        out[~hit] = src_in[near]
    return V_out, out, int((~hit).sum())


def _unite(parts: list[tuple[Float, Int, Int]]) -> tuple[Float, Int, Int] | None:
    """manifold3d union of closed, outward parts ``(V, F, src)``, each triangle's source
    carried as manifold3d's ``face_id``; None when the parts do not overlap (nothing to
    do) or manifold3d does not take them."""
    import manifold3d as m3d

    mans = []
    for V, F, src in parts:
        mesh = m3d.Mesh64(
            vert_properties=np.ascontiguousarray(V, np.float64),
            tri_verts=np.ascontiguousarray(F, np.uint64),
            face_id=np.ascontiguousarray(src, np.uint64),
        )
        man = m3d.Manifold(mesh)
        if man.status() != m3d.Error.NoError:
            return None
        mans.append(man)
    union = m3d.Manifold.batch_boolean(mans, m3d.OpType.Add)
    total = sum(m.volume() for m in mans)
    if union.status() != m3d.Error.NoError or union.volume() >= total * (1 - 1e-9):
        return None
    out = union.to_mesh64()
    return (
        np.asarray(out.vert_properties, np.float64)[:, :3].copy(),
        np.asarray(out.tri_verts, np.int64).copy(),
        np.asarray(out.face_id, np.int64).copy(),
    )


def _inside_box(inner: Float, outer: Float) -> bool:
    return bool(np.all(inner.min(0) > outer.min(0)) and np.all(inner.max(0) < outer.max(0)))


def repair_mesh(V: Float, F: Int, path: Path | None = None) -> RepairedMesh:
    """Repair a triangle soup into a closed solid as far as the libraries can (module
    comment above): merge duplicate vertices, drop degenerate and repeated triangles, then
    per component joined through 2-manifold edges make the winding consistent and fan the
    holes (trimesh), turn it outward; drop open debris (components with less than
    ``STRAY_AREA_FRACTION`` of the surface, when a closed one remains); unite overlapping
    components (manifold3d).

    Never raises for a defect: what cannot be closed comes back with ``closed=False`` and
    the defect in ``defects`` (callers fall back to a convex hull, or refuse the mesh).

    Raises:
        ConfigError: no non-degenerate triangle is left, naming ``path``.
    """
    where = path if path is not None else Path("<mesh>")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if len(F) == 0:
        raise _fail(where, "holds no triangles")
    V, F, src, merged, dropped = _clean(V, F)
    if len(F) == 0:
        raise _fail(where, "every triangle is degenerate (its corners coincide)")
    notes = []
    if dropped:
        notes.append(f"dropped {dropped} degenerate or repeated triangle(s)")
    components = _components(F)
    if len(components) == 1 and _is_closed(F) and _signed_volume(V, F) > 0:
        if merged and notes:
            notes.insert(0, f"merged {merged} duplicate vertices")
        return RepairedMesh(V, np.ascontiguousarray(F), src, "; ".join(notes))

    parts: list[tuple[Float, Int, Int]] = []  # closed components: local V, F, source
    open_parts: list[tuple[Float, Int, Int]] = []
    wound = filled = added = flipped = 0
    for idx in components:
        used, local = np.unique(F[idx], return_inverse=True)
        Vc, Fc, sc = V[used], local.reshape(-1, 3).astype(np.int64), src[idx]
        if not _is_closed(Fc):
            Fw = _fix_winding(Vc, Fc)
            if _is_closed(Fw):
                Fc, wound = Fw, wound + 1
            else:
                P, Q = _fill_fans(Vc, Fw)
                if not _is_closed(Q) or abs(_signed_volume(P, Q)) <= 0:
                    open_parts.append((Vc, Fw, sc))
                    continue
                P, sc, n_new = _track(Vc, Fw, sc, P, Q)
                Vc, Fc = P, Q
                filled, added = filled + 1, added + n_new
        parts.append((Vc, Fc, sc))
    # Outward: a component wound inward is flipped unless it sits inside another one's box
    # (a cavity, such as the inner wall of a hollow ball).
    vols = [_signed_volume(p[0], p[1]) for p in parts]
    for i, (Vc, Fc, sc) in enumerate(parts):
        cavity = vols[i] < 0 and any(
            vols[j] > 0 and _inside_box(Vc, parts[j][0]) for j in range(len(parts)) if j != i
        )
        if vols[i] < 0 and not cavity:
            parts[i] = (Vc, Fc[:, ::-1].copy(), sc)
            vols[i] = -vols[i]
            flipped += 1
    if wound:
        notes.append(f"made the winding consistent in {wound} component(s)")
    if filled:
        notes.append(f"closed the holes of {filled} component(s) with trimesh's fans ({added} "
                     "triangle(s) added, labelled as the nearest input triangle)")  # fmt: skip
    if flipped:
        notes.append(f"flipped {flipped} inside-out component(s) to point outward")
    total_area = _area(V, F)
    open_area = sum(_area(p[0], p[1]) for p in open_parts)
    if open_parts and parts and open_area < STRAY_AREA_FRACTION * total_area:
        n_tri = sum(len(p[1]) for p in open_parts)
        notes.append(f"dropped {len(open_parts)} open stray component(s) ({n_tri} triangle(s), "
                     f"{100 * open_area / total_area:.2g} % of the surface)")  # fmt: skip
        open_parts = []
    if merged and notes:
        notes.insert(0, f"merged {merged} duplicate vertices")
    if len(parts) > 1 and not open_parts and all(v > 0 for v in vols):
        united = _unite(parts)
        if united is not None:
            notes.append(f"united {len(parts)} overlapping components (manifold3d)")
            Vu, Fu, su = united
            return RepairedMesh(Vu, np.ascontiguousarray(Fu), su, "; ".join(notes))
    everything = parts + open_parts
    offsets = np.cumsum([0] + [len(p[0]) for p in everything])
    Vo = np.concatenate([p[0] for p in everything])
    Fo = np.concatenate([p[1] + o for p, o in zip(everything, offsets, strict=False)])
    so = np.concatenate([p[2] for p in everything])
    if open_parts:
        n_open, n_dup = _edge_problems(np.concatenate([p[1] for p in open_parts]))
        defects = (f"cannot be closed: {len(open_parts)} component(s) that trimesh's fans "
                   f"do not close, with {n_open} open edge(s) and {n_dup} edge(s) "
                   "used twice in one direction (shared by more than two triangles or wound "
                   "both ways)")  # fmt: skip
        return RepairedMesh(Vo, np.ascontiguousarray(Fo), so, "; ".join(notes), False, defects)
    if _signed_volume(Vo, Fo) <= 0:
        return RepairedMesh(Vo, np.ascontiguousarray(Fo), so, "; ".join(notes), False,
                            "encloses no volume (a flat or inside-out sheet)")  # fmt: skip
    return RepairedMesh(Vo, np.ascontiguousarray(Fo), so, "; ".join(notes))


def repair_watertight(V: Float, F: Int, path: Path | None = None) -> RepairedMesh:
    """:func:`repair_mesh`, refusing what it cannot close.

    Raises:
        ConfigError: no triangle is left, or the mesh is still not closed (the defect
            named), naming ``path``.
    """
    rep = repair_mesh(V, F, path)
    if not rep.closed:
        where = path if path is not None else Path("<mesh>")
        raise _fail(where, f"{rep.defects}; repair it in a mesh editor, "
                    "or load it with read_solid or a spec, which fall back to convex "
                    "pieces")  # fmt: skip
    return rep


class MeshRepairWarning(UserWarning):
    """A mesh could not be closed: a convex stand-in carries its mass and collision."""


def convex_solid(V: Float, path: Path | None = None, defects: str = "") -> tuple[Float, Int]:
    """The convex hull of ``V`` as a closed, outward triangle mesh: the solid that stands in
    for a mesh :func:`repair_mesh` cannot close (``defects``: what it said).

    Raises:
        ConfigError: the points span no volume (a flat sheet, a line), naming ``path`` and
            the defect.
    """
    return convex_union([V], path, defects)


def convex_union(
    pieces: Sequence[Float], path: Path | None = None, defects: str = ""
) -> tuple[Float, Int]:
    """manifold3d's union of the convex hulls of ``pieces`` (each (n, 3) points): a closed,
    outward solid, the stand-in for the mass of a mesh that cannot be closed.

    Raises:
        ConfigError: the hulls enclose no volume (a flat sheet, a line), naming ``path``
            and the defect.
    """
    import manifold3d as m3d

    where = path if path is not None else Path("<mesh>")
    hulls = [m3d.Manifold.hull_points(np.ascontiguousarray(p, np.float64)) for p in pieces]
    union = m3d.Manifold.batch_boolean([h for h in hulls if not h.is_empty()], m3d.OpType.Add)
    if union.is_empty() or union.volume() <= 0:
        raise _fail(where, f"{defects or 'cannot be closed'}, and its convex hull encloses "
                    "no volume (a flat sheet or a line): give the part a thickness")  # fmt: skip
    mesh = union.to_mesh64()
    return (
        np.asarray(mesh.vert_properties, np.float64)[:, :3].copy(),
        np.asarray(mesh.tri_verts, np.int64).copy(),
    )


@dataclass(frozen=True)
class Solid:
    """A mesh file as a solid (:func:`read_solid`).

    Attributes:
        repaired: the repaired surface (``repaired.closed`` False: the cleaned input).
        vertices: (V, 3) float64, the closed solid that carries the mass: the repaired mesh
            itself, or its stand-in.
        faces: (F, 3) int64, outward.
        stand_in: ``""`` when the repaired mesh is the solid, else what stands in for it.
    """

    repaired: RepairedMesh
    vertices: Float
    faces: Int
    stand_in: str


def read_solid(path: str | Path) -> Solid:
    """Read a mesh file, repair it (:func:`repair_mesh`) and, when it cannot be closed, take
    its convex hull as the solid with a :class:`MeshRepairWarning` naming the file and the
    defect. The loading path of a mesh without a spec (a spec's ``mesh_spec.load`` does the
    same, with its collision pieces as the stand-in).

    Raises:
        ConfigError: the file cannot be read (:func:`read_mesh`), or it cannot be closed and
            its convex hull is flat, naming the file and the defect.
    """
    path = Path(path)
    raw = read_mesh(path)
    rep = repair_mesh(raw.vertices, raw.faces, path)
    if rep.closed:
        return Solid(rep, rep.vertices, rep.faces, "")
    V, F = convex_solid(rep.vertices, path, rep.defects)
    warnings.warn(
        f"mesh file {path}: {rep.defects}; its convex hull stands in for its mass and collision",
        MeshRepairWarning,
        stacklevel=2,
    )
    return Solid(rep, V, F, "convex hull")
