"""Reading users' mesh files (through trimesh) and repairing them into watertight solids.

Formats: STL (binary and ASCII), PLY, OBJ (with ``o``/``g`` groups and ``usemtl`` materials;
the ``.mtl`` file must lie beside it for material names), GLB and GLTF (nodes, meshes and
materials; node transforms are applied). Every failure raises
:class:`~taskgrasp_core.errors.ConfigError` naming the file and what is wrong, because the
file is a setting the user gave.

Face order is kept: the triangles of a file are numbered in the order the file lists them
(for a file with several groups or nodes: group after group, in the file's order), so label
files can refer to them; :func:`repair_watertight` reports for every output triangle the input
triangle it came from (``face_source``).
"""

from __future__ import annotations

import hashlib
import json
import re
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


@dataclass(frozen=True)
class RepairedMesh:
    """A closed, consistently wound, outward-facing triangle mesh.

    Attributes:
        vertices: (V, 3) float64, units of the input.
        faces: (F, 3) int64, counter-clockwise seen from outside.
        face_source: (F,) int64 index of the input triangle each triangle came from; a
            triangle added to close a hole takes the input triangle across the hole's edge.
        note: what the repair did, ``""`` when the input was already watertight.
    """

    vertices: Float
    faces: Int
    face_source: Int
    note: str


def _edge_problems(F: Int) -> tuple[int, int]:
    """(boundary half-edges, half-edges used twice) of a triangle list."""
    he = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = int(F.max()) + 1
    code = he[:, 0] * n + he[:, 1]
    twin = he[:, 1] * n + he[:, 0]
    uniq, counts = np.unique(code, return_counts=True)
    dup = int((counts > 1).sum())
    open_ = int((~np.isin(twin, uniq)).sum())
    return open_, dup


def repair_watertight(V: Float, F: Int, path: Path | None = None) -> RepairedMesh:
    """Merge duplicate vertices, drop degenerate and repeated triangles, make the winding
    consistent, close boundary loops with fans, and turn the faces outward.

    Raises:
        ConfigError: the mesh is still not closed and 2-manifold afterwards (edges shared by
            more than two triangles, holes whose rims touch), naming ``path``.
    """
    where = path if path is not None else Path("<mesh>")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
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
    F, src = F[keep], src[keep]
    if len(F) < 4:
        raise _fail(where, f"only {len(F)} non-degenerate triangle(s); a solid needs 4 or more")
    notes = []
    if dropped:
        notes.append(f"dropped {dropped} degenerate or repeated triangle(s)")
    _, dup = _edge_problems(F)
    if dup:
        import trimesh

        tm = trimesh.Trimesh(V, F, process=False)
        trimesh.repair.fix_winding(tm)
        F = np.asarray(tm.faces, dtype=np.int64)
        if _edge_problems(F)[1] < dup:
            notes.append("made the winding consistent")
    he = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    owner = np.repeat(np.arange(len(F)), 3)
    half = {(int(a), int(b)): int(o) for (a, b), o in zip(he, owner, strict=True)}
    boundary = [(a, b) for (a, b) in half if (b, a) not in half]
    if boundary:
        nxt: dict[int, int] = {}
        for a, b in boundary:
            if a in nxt:
                raise _fail(
                    where,
                    f"cannot be repaired: vertex {a} starts two open edges (holes touching "
                    "at a vertex); close the holes in a mesh editor",
                )
            nxt[a] = b
        new_faces, new_src, new_verts = [], [], []
        while nxt:
            start, cur = next(iter(nxt.items()))
            loop = [start]
            del nxt[start]
            while cur != start and cur in nxt:
                loop.append(cur)
                cur = nxt.pop(cur)
            c = len(V) + len(new_verts)
            new_verts.append(V[loop].mean(0))
            for i in range(len(loop)):
                a, b = loop[i], loop[(i + 1) % len(loop)]
                new_faces.append((b, a, c))  # opposite to the boundary half-edge
                new_src.append(src[half[(a, b)]])
        V = np.concatenate([V, np.asarray(new_verts)])
        F = np.concatenate([F, np.asarray(new_faces, dtype=np.int64)])
        src = np.concatenate([src, np.asarray(new_src, dtype=np.int64)])
        notes.append(f"closed {len(new_verts)} boundary loop(s) ({len(boundary)} open edges)")
    open_, dup = _edge_problems(F)
    if open_ or dup:
        raise _fail(where, f"not watertight after repair: {open_} open and {dup} non-manifold "
                    "edge(s) (shared by more than two triangles or wound both ways); repair "
                    "it in a mesh editor or give collision: hull")  # fmt: skip
    from taskgrasp_plugins.objects import meshing as mg

    vol = mg.signed_volume(V, F)
    if abs(vol) < 1e-30:
        raise _fail(where, "encloses no volume (a flat or inside-out sheet)")
    if vol < 0:
        F = F[:, ::-1]
        notes.append("flipped faces to point outward")
    if merged and notes:
        notes.insert(0, f"merged {merged} duplicate vertices")
    return RepairedMesh(V, np.ascontiguousarray(F), src, "; ".join(notes))
