"""Which library repairs the most: every mesh of the corpus through each candidate repair.

Run: ``.venv/bin/python benchmarks/bench_mesh_repair.py [--baseline COMMIT] [--markdown]``.

The corpus is ``tests/data/corpus/corpus.yaml`` (33 files and a 116k-triangle hammer made
here by subdivision). Each candidate gets the file's triangles as ``mesh_io.read_mesh``
returns them and does what its documentation recommends for making a closed solid:

* ``trimesh``: ``process=True`` (merge vertices, drop degenerate and repeated triangles),
  ``repair.fix_normals`` (winding and inversion per body), ``repair.fill_holes(use_fan=True)``;
* ``open3d``: remove duplicated vertices and triangles, degenerate triangles, non-manifold
  edges; the tensor API's ``fill_holes`` (VTK); ``orient_triangles``; outward by volume;
* ``pymeshfix`` (when importable; it is not a dependency: GPL-3, install it beside, e.g.
  ``pip install --target /tmp/pmf pymeshfix`` and ``PYTHONPATH=/tmp/pmf``):
  ``MeshFix(V, F).repair(remove_smallest_components=False)`` on the whole mesh (vertices merged
  first: MeshFix takes an STL's unmerged triangles for 1,000 pieces);
* ``manifold3d``: ``Mesh64.merge()`` and ``Manifold(mesh)`` (it repairs nothing; it takes a
  closed 2-manifold or refuses);
* ``taskgrasp``: ``mesh_io.repair_mesh`` of this checkout (per piece joined through
  2-manifold edges trimesh's winding and fans, manifold3d's union of overlapping bodies);
* ``baseline`` (with ``--baseline COMMIT``): ``mesh_io.repair_watertight`` as it was at that
  commit (``git show``), e.g. the hand-written repair this one replaced.

Per mesh and candidate: ``Y`` closed (every edge in exactly two triangles wound opposite ways,
by vertex index, positive volume), ``n`` not closed, ``ERR <type>`` an
exception; the volume error against the reference volume where the corpus knows it (the
file itself when closed, after uniting overlapping bodies, or the undamaged original); the
time in milliseconds. Times are one run on whatever machine runs it: compare columns.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import types
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "corpus"
Arrays = tuple[np.ndarray, np.ndarray]


def _merge(V: np.ndarray, F: np.ndarray) -> Arrays:
    key = np.round(V / 1e-7).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    F = inv.ravel()[F]
    ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    return V[first], F[ok]


def closed_volume(V: np.ndarray, F: np.ndarray) -> tuple[bool, float]:
    """(closed, signed volume) by the one rule every candidate is judged by (module doc):
    by vertex index, as the loader uses the mesh (bodies that touch at a point stay apart)."""
    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    if len(F) < 4:
        return False, 0.0
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    vol = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
    he = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = len(V)
    code, twin = he[:, 0] * n + he[:, 1], he[:, 1] * n + he[:, 0]
    uniq, counts = np.unique(code, return_counts=True)
    ok = counts.max() == 1 and bool(np.isin(twin, uniq).all())
    return bool(ok and vol > 0), vol


def r_trimesh(V: np.ndarray, F: np.ndarray) -> Arrays:
    import trimesh

    m = trimesh.Trimesh(V, F, process=True, validate=True)
    trimesh.repair.fix_normals(m, multibody=True)
    trimesh.repair.fill_holes(m, use_fan=True)
    return np.asarray(m.vertices), np.asarray(m.faces)


def r_open3d(V: np.ndarray, F: np.ndarray) -> Arrays:
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32))
    )
    m.remove_duplicated_vertices()
    m.remove_degenerate_triangles()
    m.remove_duplicated_triangles()
    m.remove_non_manifold_edges()
    m.remove_unreferenced_vertices()
    t = o3d.t.geometry.TriangleMesh()
    t.vertex.positions = o3d.core.Tensor(np.asarray(m.vertices))
    t.triangle.indices = o3d.core.Tensor(np.asarray(m.triangles).astype(np.int64))
    t = t.fill_holes()
    out = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(t.vertex.positions.numpy().astype(np.float64)),
        o3d.utility.Vector3iVector(t.triangle.indices.numpy().astype(np.int32)),
    )
    out.orient_triangles()
    V2, F2 = np.asarray(out.vertices), np.asarray(out.triangles).astype(np.int64)
    if len(F2) and closed_volume(V2, F2)[1] < 0:
        F2 = F2[:, ::-1]
    return V2, F2


def r_pymeshfix(V: np.ndarray, F: np.ndarray) -> Arrays:
    import pymeshfix

    V, F = _merge(V, F)
    fix = pymeshfix.MeshFix(np.ascontiguousarray(V), np.ascontiguousarray(F, np.int32))
    fix.repair(joincomp=False, remove_smallest_components=False)
    return np.asarray(fix.points), np.asarray(fix.faces)


def r_manifold3d(V: np.ndarray, F: np.ndarray) -> Arrays:
    import manifold3d as m3d

    mesh = m3d.Mesh64(
        vert_properties=np.ascontiguousarray(V), tri_verts=np.ascontiguousarray(F, np.uint64)
    )
    mesh.merge()
    man = m3d.Manifold(mesh)
    if man.status() != m3d.Error.NoError:
        raise ValueError(f"manifold3d: {man.status()}")
    out = man.to_mesh64()
    return np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts).astype(np.int64)


def r_taskgrasp(V: np.ndarray, F: np.ndarray) -> Arrays:
    from taskgrasp_plugins.objects import mesh_io

    rep = mesh_io.repair_mesh(V, F)
    return rep.vertices, rep.faces


def baseline(commit: str) -> Callable[[np.ndarray, np.ndarray], Arrays]:
    """``repair_watertight`` of ``mesh_io.py`` at ``commit``, loaded from git."""
    src = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{commit}:plugins/objects/mesh_io.py"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    mod = types.ModuleType(f"mesh_io_{commit}")
    sys.modules[mod.__name__] = mod  # dataclasses look their module up
    exec(compile(src, f"mesh_io@{commit}", "exec"), mod.__dict__)

    def run(V: np.ndarray, F: np.ndarray) -> Arrays:
        rep = mod.repair_watertight(V, F)
        return rep.vertices, rep.faces

    return run


def reference_volume(entry: dict, raw_of: Callable[[Path], Arrays], path: Path) -> float | None:
    """The true volume (corpus.yaml ``reference``): the closed file itself (overlapping
    bodies united by manifold3d), or the undamaged original's."""
    ref = entry.get("reference")
    if ref is None:
        return None
    from taskgrasp_plugins.objects import mesh_io

    V, F = raw_of(path if ref == "self" else (CORPUS / ref).resolve())
    rep = mesh_io.repair_mesh(V, F)
    return closed_volume(rep.vertices, rep.faces)[1] if rep.closed else None


def main(argv: list[str] | None = None) -> int:
    """Command line (module doc): prints one row per mesh and a summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="git commit whose mesh_io.repair_watertight to add")
    ap.add_argument("--markdown", action="store_true", help="a Markdown table")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "tools"))
    import make_corpus

    from taskgrasp_plugins.objects import mesh_io

    warnings.filterwarnings("ignore")
    cands: dict[str, Callable[[np.ndarray, np.ndarray], Arrays]] = {}
    if args.baseline:
        cands[f"baseline {args.baseline[:7]}"] = baseline(args.baseline)
    cands.update(trimesh=r_trimesh, open3d=r_open3d)
    try:
        import pymeshfix  # noqa: F401

        cands["pymeshfix"] = r_pymeshfix
    except ImportError:
        print("(pymeshfix not importable: its column left out)", file=sys.stderr)
    cands.update(manifold3d=r_manifold3d, taskgrasp=r_taskgrasp)
    corpus = yaml.safe_load((CORPUS / "corpus.yaml").read_text())["meshes"]

    def raw_of(p: Path) -> Arrays:
        raw = mesh_io.read_mesh(p)
        return raw.vertices, raw.faces

    closed = dict.fromkeys(cands, 0)
    within = dict.fromkeys(cands, 0)
    crashes = dict.fromkeys(cands, 0)
    total_ms = dict.fromkeys(cands, 0.0)
    n_ref = 0
    sep = " | " if args.markdown else "  "
    head = ["mesh", "triangles", *cands]
    print(("| " if args.markdown else "") + sep.join(head) + (" |" if args.markdown else ""))
    if args.markdown:
        print("|" + "---|" * len(head))
    with tempfile.TemporaryDirectory() as tmp:
        for name, entry in corpus.items():
            if entry["file"] == "generated":
                path = make_corpus.subdivided_hammer(Path(tmp) / f"{name}.stl")
            else:
                path = CORPUS / entry["file"]
            V, F = raw_of(path)
            ref = reference_volume(entry, raw_of, path)
            n_ref += ref is not None
            cells = [name, f"{len(F):,}"]
            for key, fn in cands.items():
                t0 = time.perf_counter()
                try:
                    V2, F2 = fn(V.copy(), F.copy())
                    ok, vol = closed_volume(V2, F2)
                    ms = 1000 * (time.perf_counter() - t0)
                    cell = "Y" if ok else "n"
                    closed[key] += ok
                    if ok and ref is not None:
                        err = 100 * (vol - ref) / ref
                        cell += f" {err:+.1f}%" if abs(err) < 1000 else " >1000%"
                        within[key] += abs(err) < 1.0
                except Exception as exc:  # a candidate's crash is a result, not a stop
                    ms = 1000 * (time.perf_counter() - t0)
                    cell = f"ERR {type(exc).__name__}"
                    crashes[key] += 1
                total_ms[key] += ms
                cells.append(f"{cell} {ms:.0f}ms")
            print(("| " if args.markdown else "") + sep.join(cells)
                  + (" |" if args.markdown else ""), flush=True)  # fmt: skip
    n = len(corpus)
    summary = [
        ("closed", {k: f"{closed[k]}/{n}" for k in cands}),
        (f"volume within 1 % (of {n_ref} known)", {k: f"{within[k]}/{n_ref}" for k in cands}),
        ("exceptions", {k: str(crashes[k]) for k in cands}),
        ("total time", {k: f"{total_ms[k] / 1000:.2f} s" for k in cands}),
    ]
    for label, row in summary:
        cells = [f"**{label}**" if args.markdown else label, "", *row.values()]
        print(("| " if args.markdown else "") + sep.join(cells) + (" |" if args.markdown else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
