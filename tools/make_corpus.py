"""Writes the mesh corpus of tests/data/corpus/ (docs/objects.md, "Mesh corpus").

    python tools/make_corpus.py [FOLDER]        (default: tests/data/corpus)

Three kinds of meshes, none made by a generator of this repository:

* ``pybullet/``: meshes shipped in the ``pybullet_data`` package, copied as they are (their
  defects are real: CAD exports with holes touching at vertices, edges shared by three or
  four triangles, unmerged STL triangles, overlapping convex pieces, a flat cloth);
* ``modelled/``: tools modelled by hand below with manifold3d's CSG primitives (cube,
  cylinder, sphere, revolve, hull, boolean union and difference) and written in the file
  formats users bring: a ladle, a jug, a mallet, a scrub brush, a screwdriver, a dustpan and
  an open-end wrench;
* ``damaged/``: the shipped examples of ``plugins/objects/specs`` damaged on purpose, one
  defect each (holes whose rims do not close, flipped faces, duplicated faces, an inside-out
  shell, floating debris components, an edge shared by three triangles).

A 100k+ triangle mesh is not committed: :func:`subdivided_hammer` makes it from the shipped
hammer scan at test time. Every output is deterministic (fixed seeds, manifold3d 3.5's
booleans), so rerunning the script changes no file; tests/objects/test_corpus.py checks
that for the modelled and damaged meshes.
"""

from __future__ import annotations

import argparse
import io
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import manifold3d as m3d
import numpy as np
from numpy.typing import NDArray

Float = NDArray[np.float64]
Int = NDArray[np.int64]
ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "corpus"
SPECS = ROOT / "plugins" / "objects" / "specs"
SEGMENTS = 48

# (path inside pybullet_data, file name in pybullet/): small files, each with a defect (or
# none: the controls) that real users' files have.
PYBULLET = (
    ("objects/mug.obj", "mug.obj"),
    ("objects/mug_col.obj", "mug_col.obj"),
    ("lego/lego.obj", "lego.obj"),
    ("racecar/meshes/hokuyo.obj", "hokuyo.obj"),
    ("l_finger.stl", "l_finger.stl"),
    ("l_finger_tip.stl", "l_finger_tip.stl"),
    ("kuka_iiwa/meshes/link_1.stl", "kuka_link_1.stl"),
    ("kuka_iiwa/meshes/link_7.stl", "kuka_link_7.stl"),
    ("husky/meshes/bumper.stl", "husky_bumper.stl"),
    ("franka_panda/meshes/collision/link6.obj", "panda_link6_collision.obj"),
    ("laikago/upper_leg_left_lores.obj", "laikago_upper_leg_lores.obj"),
    ("quadruped/microtaur/fr13_s102_lowerscaled.stl", "microtaur_frame.stl"),
    ("gripper/meshes/l_gripper_tip_scaled.stl", "pr2_gripper_tip.stl"),
    ("duck_vhacd.obj", "duck_vhacd.obj"),
    ("teddy2_VHACD_CHs.obj", "teddy_vhacd.obj"),
    ("toys/cube.obj", "toy_cube.obj"),
    ("torus/torus_textured.obj", "torus.obj"),
    ("bunny.obj", "bunny.obj"),
    ("cloth_z_up.obj", "cloth.obj"),
    ("random_urdfs/000/000.obj", "random_000.obj"),
)


# --------------------------------------------------------------------------------------------
# Writers (plain formats, fixed number formatting: reruns give the same bytes)
# --------------------------------------------------------------------------------------------


def _arrays(man: m3d.Manifold) -> tuple[Float, Int]:
    mesh = man.to_mesh64()
    return (
        np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy(),
        np.asarray(mesh.tri_verts, dtype=np.int64).copy(),
    )


def _parts(pieces: Sequence[tuple[str, m3d.Manifold]]) -> tuple[Float, Int, list[str]]:
    """Union of named pieces, and the name of the piece each output triangle came from
    (manifold3d's run_original_id tracks every triangle through the boolean)."""
    ids = {}
    mans = []
    for name, man in pieces:
        o = man.as_original()
        ids[o.original_id()] = name
        mans.append(o)
    union = m3d.Manifold.batch_boolean(mans, m3d.OpType.Add)
    mesh = union.to_mesh64()
    run_id = np.asarray(mesh.run_original_id)
    run_index = np.asarray(mesh.run_index)
    names = []
    for r, oid in enumerate(run_id):
        names += [ids[int(oid)]] * int((run_index[r + 1] - run_index[r]) // 3)
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy()
    F = np.asarray(mesh.tri_verts, dtype=np.int64).copy()
    return V, F, names


def write_stl(path: Path, V: Float, F: Int, ascii_: bool = False) -> None:
    """Binary (or ASCII) STL, one unmerged triangle after another as STL stores them."""
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    if ascii_:
        lines = ["solid corpus"]
        for t, nn in zip(tri, n, strict=True):
            lines.append(f"  facet normal {nn[0]:.6e} {nn[1]:.6e} {nn[2]:.6e}")
            lines.append("    outer loop")
            lines += [f"      vertex {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}" for p in t]
            lines.append("    endloop")
            lines.append("  endfacet")
        lines.append("endsolid corpus")
        path.write_text("\n".join(lines) + "\n")
        return
    rec = np.zeros(
        len(F),
        dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")],
    )
    rec["n"] = n
    rec["v"] = tri
    header = b"taskgrasp corpus (tools/make_corpus.py)".ljust(80, b" ")
    path.write_bytes(header + np.uint32(len(F)).tobytes() + rec.tobytes())


def write_obj(path: Path, V: Float, F: Int, groups: Sequence[str] | None = None) -> None:
    """OBJ with one ``g`` group per run of equal names (file order kept)."""
    out = io.StringIO()
    out.write("# taskgrasp corpus (tools/make_corpus.py)\n")
    for p in V:
        out.write(f"v {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}\n")
    last = None
    for i, f in enumerate(F):
        if groups is not None and groups[i] != last:
            last = groups[i]
            out.write(f"g {last}\n")
        out.write(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n")
    path.write_text(out.getvalue())


def write_ply(path: Path, V: Float, F: Int) -> None:
    """Binary little-endian PLY (float32 vertices, uchar/int32 faces)."""
    head = (
        "ply\nformat binary_little_endian 1.0\ncomment taskgrasp corpus\n"
        f"element vertex {len(V)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    face = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
    face["n"] = 3
    face["i"] = F
    path.write_bytes(head.encode() + V.astype("<f4").tobytes() + face.tobytes())


def write_glb(path: Path, nodes: Sequence[tuple[str, Float, Int]]) -> None:
    """GLB with one node, mesh and material per named piece (trimesh's exporter)."""
    import trimesh

    scene = trimesh.Scene()
    for name, V, F in nodes:
        mesh = trimesh.Trimesh(V, F, process=False)
        mesh.visual = trimesh.visual.TextureVisuals(
            material=trimesh.visual.material.PBRMaterial(name=name)
        )
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    path.write_bytes(scene.export(file_type="glb"))


# --------------------------------------------------------------------------------------------
# Hand-modelled tools (manifold3d CSG)
# --------------------------------------------------------------------------------------------


def _rod(p0: Sequence[float], p1: Sequence[float], r: float, segments: int = 24) -> m3d.Manifold:
    """Cylinder of radius r from p0 to p1."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    d = b - a
    L = float(np.linalg.norm(d))
    cyl = m3d.Manifold.cylinder(L, r, r, segments)
    z = d / L
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.c_[x, y, z, a]  # (3, 4) columns: the cylinder's x, y, z axes and its base
    return cyl.transform(T)


def ladle() -> tuple[Float, Int]:
    """A soup ladle in millimetres: a hemispherical bowl (R 45, wall 2.5) and a flat handle
    rising at 25 degrees, 250 mm long, with a hanging hole at the butt. Bowl centre at
    (0, 0, 45): the bowl's bottom rests on z = 0."""
    bowl = m3d.Manifold.sphere(45.0, 96) - m3d.Manifold.sphere(42.5, 96)
    bowl = bowl.trim_by_plane([0.0, 0.0, -1.0], 0.0).translate([0.0, 0.0, 45.0])
    ang = np.radians(25.0)
    u = np.array([-np.cos(ang), 0.0, np.sin(ang)])  # handle direction, from the rim outward
    p0 = np.array([-43.75, 0.0, 45.0 - 2.0])
    L = 250.0
    strip = m3d.Manifold.cube([L, 16.0, 4.0], True)
    # rotate the strip's x onto u (about y), centre it halfway along the handle
    R = np.array([[u[0], 0.0, -u[2]], [0.0, 1.0, 0.0], [u[2], 0.0, u[0]]])
    strip = strip.transform(np.c_[R, p0 + u * (L / 2)])
    n = np.array([-u[2], 0.0, u[0]])  # the strip's normal: the hanging hole's axis
    c = p0 + u * (L - 14)
    hole = _rod(c - 10 * n, c + 10 * n, 4.0)
    return _arrays((bowl + strip) - hole)


def jug() -> tuple[Float, Int]:
    """A 1 l stoneware jug in metres: a body of revolution (base radius 60 mm, 200 mm tall,
    4 mm wall, 6 mm floor) and a C handle on +x (tube radius 9 mm) from z 50 to 170 mm."""
    outer = [(0.0, 0.0), (0.058, 0.0), (0.062, 0.006), (0.060, 0.120), (0.054, 0.200),
             (0.0, 0.200)]  # fmt: skip
    inner = [(0.0, 0.006), (0.057, 0.006), (0.056, 0.120), (0.050, 0.201), (0.0, 0.201)]
    body = m3d.Manifold.revolve(m3d.CrossSection([np.array(outer)]), 96)
    cavity = m3d.Manifold.revolve(m3d.CrossSection([np.array(inner)]), 96)
    ring = m3d.Manifold.revolve(
        m3d.CrossSection.circle(0.009, 32).translate([0.06, 0.0]), 96
    )  # a torus about z, major radius 60 mm
    # stand the torus in the x-z plane, keep its +x half, centre it on the wall at z = 0.11
    ring = ring.rotate([90.0, 0.0, 0.0]).trim_by_plane([1.0, 0.0, 0.0], 0.0)
    handle = ring.translate([0.040, 0.0, 0.110])
    return _arrays((body + handle) - cavity)


def mallet() -> tuple[Float, Int, list[str]]:
    """A rubber mallet in centimetres: a 30 cm wooden handle (radius 1.3) along x into a
    cylindrical head (radius 3.2, 10 cm long along y) centred at x = 30, z = 3.2. Groups
    ``handle`` and ``head``."""
    head = m3d.Manifold.cylinder(10.0, 3.2, 3.2, 64, True).rotate([90.0, 0.0, 0.0])
    head = head.translate([30.0, 0.0, 3.2])
    handle = _rod([0.0, 0.0, 3.2], [30.0, 0.0, 3.2], 1.3, 32)
    V, F, names = _parts([("handle", handle), ("head", head)])
    order = np.argsort(np.asarray(names) == "head", kind="stable")  # handle first
    return V, F[order], [names[i] for i in order]


def scrub_brush() -> list[tuple[str, Float, Int]]:
    """A scrub brush in metres, Y up (as glTF files are): a block 160 x 60 x 20 mm, 24 nylon
    tufts (radius 3 mm, 25 mm long, each sunk 5 mm into the block: separate, overlapping
    bodies as CAD exports leave them) and a round handle (radius 11 mm) rising 10 degrees
    from the block's -x end for 130 mm. Nodes ``handle``, ``block``, ``bristles``."""
    block = m3d.Manifold.cube([0.160, 0.060, 0.020], True).translate([0.0, 0.0, 0.030])
    tufts = [
        m3d.Manifold.cylinder(0.025, 0.003, 0.003, 16).translate([x, y, 0.0])
        for x in np.linspace(-0.065, 0.065, 8)
        for y in (-0.018, 0.0, 0.018)
    ]
    bristles = m3d.Manifold.compose(tufts)
    ang = np.radians(10.0)
    p0 = np.array([-0.070, 0.0, 0.030])
    p1 = p0 + 0.130 * np.array([-np.cos(ang), 0.0, np.sin(ang)])
    handle = _rod(p0, p1, 0.011, 32)
    Y_up = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # z-up -> y-up
    out = []
    for name, man in (("handle", handle), ("block", block), ("bristles", bristles)):
        V, F = _arrays(man)
        out.append((name, V @ Y_up.T, F))
    return out


def screwdriver() -> tuple[Float, Int]:
    """A flat-blade screwdriver in millimetres along +x: a fluted handle (radius 14, 100 long,
    six flutes), a shaft (radius 3) to x = 220, a flat blade to x = 230 (0.8 mm at the tip)."""
    prof = [(0.0, 0.0), (11.0, 0.0), (14.0, 6.0), (14.0, 80.0), (10.0, 100.0), (0.0, 100.0)]
    handle = m3d.Manifold.revolve(m3d.CrossSection([np.array(prof)]), 64)
    for k in range(6):
        a = 2 * np.pi * k / 6
        c = 16.5 * np.array([np.cos(a), np.sin(a)])
        handle -= _rod([c[0], c[1], 10.0], [c[0], c[1], 78.0], 3.4, 24)
    # the handle along +x: z -> x
    R = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    handle = handle.transform(np.c_[R, np.zeros(3)])
    shaft = _rod([99.0, 0.0, 0.0], [220.0, 0.0, 0.0], 3.0, 24)
    end = m3d.Manifold.cylinder(0.01, 3.0, 3.0, 24).rotate([0.0, 90.0, 0.0])
    end = end.translate([220.0, 0.0, 0.0])
    tip = m3d.Manifold.cube([0.01, 6.0, 0.8], True).translate([230.0, 0.0, 0.0])
    blade = m3d.Manifold.batch_hull([end, tip])
    V, F = _arrays(m3d.Manifold.batch_boolean([handle, shaft, blade], m3d.OpType.Add))
    # the revolve leaves the resting side at -z; lift so the handle rests on z = 0
    return V + [0.0, 0.0, 14.0], F


def dustpan() -> tuple[Float, Int]:
    """A dustpan in metres: a 2.5 mm floor 220 deep (x) by 250 wide (y), a back wall 80 mm
    tall at x = 0, side walls sloping to the front lip at x = 220, and a tube handle (radius
    12 mm) from the back wall 150 mm toward -x at z = 50 mm."""
    t = 0.0025
    floor = m3d.Manifold.cube([0.220, 0.250, t]).translate([0.0, -0.125, 0.0])
    back = m3d.Manifold.cube([t, 0.250, 0.080]).translate([0.0, -0.125, 0.0])
    side_pts = np.array([[0.0, 0.0], [0.220, 0.0], [0.0, 0.080]])  # x-z triangle
    side = m3d.Manifold.extrude(m3d.CrossSection([side_pts]), t).rotate([90.0, 0.0, 0.0])
    sides = [side.translate([0.0, 0.125, 0.0]), side.translate([0.0, -0.125 + t, 0.0])]
    lip = m3d.Manifold.batch_hull(
        [m3d.Manifold.cube([0.001, 0.250, t]).translate([0.215, -0.125, 0.0]),
         m3d.Manifold.cube([0.001, 0.250, 0.0005]).translate([0.232, -0.125, 0.0])]
    )  # fmt: skip
    handle = _rod([-0.150, 0.0, 0.050], [0.001, 0.0, 0.050], 0.012, 32)
    parts = [floor, back, *sides, lip, handle]
    return _arrays(m3d.Manifold.batch_boolean(parts, m3d.OpType.Add))


def wrench() -> tuple[Float, Int]:
    """An open-end / ring spanner in millimetres, 6 mm thick, 180 mm long along x: a 13 mm
    open jaw at x = 0 and a 13 mm ring with a 12-point hole at x = 180 (no class fits)."""
    thick = 6.0
    head0 = m3d.Manifold.cylinder(thick, 16.0, 16.0, 64)
    head1 = m3d.Manifold.cylinder(thick, 13.0, 13.0, 64).translate([180.0, 0.0, 0.0])
    shank = m3d.Manifold.batch_hull(
        [m3d.Manifold.cylinder(thick, 6.0, 6.0, 32).translate([20.0, 0.0, 0.0]),
         m3d.Manifold.cylinder(thick, 7.0, 7.0, 32).translate([165.0, 0.0, 0.0])]
    )  # fmt: skip
    jaw = m3d.Manifold.cube([30.0, 13.0, 3 * thick], True).translate([-9.0, 0.0, 0.0])
    ring = m3d.Manifold.cylinder(3 * thick, 7.5, 7.5, 12).translate([180.0, 0.0, -thick])
    return _arrays((head0 + head1 + shank) - jaw - ring)


# --------------------------------------------------------------------------------------------
# Damaged shipped examples
# --------------------------------------------------------------------------------------------


def _read(name: str) -> tuple[Float, Int]:
    import trimesh

    m = trimesh.load(str(SPECS / name), force="mesh", process=False)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _merged(V: Float, F: Int) -> tuple[Float, Int]:
    key = np.round(V / 1e-7).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return V[first], inv.ravel()[F]


def hammer_open_rims() -> tuple[Float, Int]:
    """The hammer scan with a hole in the handle whose rim carries a flap: the triangles
    within 8 mm of a point on the handle removed (the hole's rim touches itself at a vertex)
    and a triangle hung on an interior edge next to it (that edge is shared by three
    triangles; the flap's free edges are a boundary chain that closes into no loop). The
    hand-written repair refused it ("vertex 248 starts two open edges")."""
    V, F = _merged(*_read("hammer_scan.stl"))
    c = np.array([80.0, -40.0, 14.0])
    cent = V[F].mean(1)
    d = np.linalg.norm(cent - c, axis=1)
    keep = d > 8.0
    F2 = F[keep]
    # an interior edge of the first kept triangle just outside the hole
    i = int(np.flatnonzero(keep)[np.argmin(np.where(keep, d, np.inf)[keep])])
    a, b = F[i, 0], F[i, 1]
    tip = (V[a] + V[b]) / 2 + np.array([0.0, 0.0, 6.0])
    V2 = np.vstack([V, tip])
    return V2, np.vstack([F2, [b, a, len(V)]])


def brush_flipped() -> tuple[Float, Int]:
    """The ASCII brush with a seeded 12 % of its triangles wound the other way."""
    V, F = _read("brush_ascii.stl")
    rng = np.random.default_rng(21)
    flip = rng.random(len(F)) < 0.12
    F = F.copy()
    F[flip] = F[flip][:, ::-1]
    return V, F


def spoon_duplicated() -> tuple[Float, Int, list[str]]:
    """The OBJ spoon with every 5th triangle listed twice (once more in its group, at the
    group's end) and 20 triangles also listed the other way round (a two-sided patch)."""
    from taskgrasp_plugins.objects import mesh_io

    raw = mesh_io.read_mesh(SPECS / "spoon.obj")
    Fs: list[Int] = []
    names: list[str] = []
    for g in raw.groups:
        f = raw.faces[g.faces]
        dup = f[::5]
        two = f[1:41:2][:, ::-1]
        block = np.vstack([f, dup, two])
        Fs.append(block)
        names += [g.names[0]] * len(block)
    return raw.vertices, np.vstack(Fs), names


def _scene_nodes(name: str) -> list[tuple[str, Any, Float]]:
    """(node name, trimesh geometry, its vertices posed by the node's transform) of every
    node of a shipped GLB/GLTF example, in the file's order."""
    import trimesh

    scene = trimesh.load(str(SPECS / name), force="scene", process=False)
    out = []
    for node in scene.graph.nodes_geometry:
        T, gname = scene.graph[node]
        g = scene.geometry[gname]
        V = np.asarray(g.vertices) @ np.asarray(T)[:3, :3].T + np.asarray(T)[:3, 3]
        out.append((str(node), g, V))
    return out


def cup_inside_out() -> list[tuple[str, Float, Int]]:
    """The GLB mug with every triangle of every node wound inward (an inside-out shell)."""

    return [
        (str(g.visual.material.name), V, np.asarray(g.faces)[:, ::-1].copy())
        for _, g, V in _scene_nodes("cup.glb")
    ]


def screwdriver_debris() -> tuple[Float, Int, int]:
    """The PLY screwdriver with three floating debris specks 2-3 mm across, 10-20 mm off the
    handle, as a scanner leaves them: two closed icospheres and an open cap (half of one);
    returns the number of vertices added."""
    import trimesh

    V, F = _read("screwdriver.ply")
    n0 = len(V)
    c = V.mean(0)
    Vs, Fs = [V], [F]
    for k, (off, r) in enumerate(((0.02, 0.0015), (-0.015, 0.001), (0.012, 0.0012))):
        s = trimesh.creation.icosphere(subdivisions=1, radius=r)
        d = np.array([off, -off, off * 0.5])
        f = np.asarray(s.faces)
        if k == 2:  # a speck seen from one side only: an open cap
            f = f[np.asarray(s.triangles_center)[:, 2] > 0]
        Fs.append(f + sum(len(v) for v in Vs))
        Vs.append(np.asarray(s.vertices) + c + d + 0.001 * k)
    return np.vstack(Vs), np.vstack(Fs), len(np.vstack(Vs)) - n0


def dustpan_fin() -> tuple[list[tuple[str, Float, Int]], int]:
    """The GLTF dustpan with one stray triangle hung on an edge of the floor (that edge is
    shared by three triangles): the file's last triangle. Returns the nodes and the index of
    the triangle whose edge carries the fin."""

    nodes = [
        (node, V, np.asarray(g.faces, dtype=np.int64))
        for node, g, V in _scene_nodes("dustpan.gltf")
    ]
    name, V, F = nodes[-1]
    i = len(F) // 2
    a, b = F[i, 0], F[i, 1]
    tip = (V[a] + V[b]) / 2 + np.array([0.0, 0.02, 0.0])  # y is up in the file
    nodes[-1] = (name, np.vstack([V, tip]), np.vstack([F, [a, b, len(V)]]))
    return nodes, i


def subdivided_hammer(out: Path, min_faces: int = 100_000) -> Path:
    """The hammer scan subdivided (each triangle into four) until it has ``min_faces``
    triangles, as a binary STL at ``out`` (made at test time, not committed)."""
    import trimesh

    V, F = _merged(*_read("hammer_scan.stl"))
    while len(F) < min_faces:
        V, F = trimesh.remesh.subdivide(V, F)
    write_stl(out, np.asarray(V), np.asarray(F))
    return out


# --------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------


def _write_gltf_embedded(path: Path, nodes: Sequence[tuple[str, Float, Int]]) -> None:
    import trimesh

    scene = trimesh.Scene()
    for name, V, F in nodes:
        scene.add_geometry(trimesh.Trimesh(V, F, process=False), node_name=name, geom_name=name)
    path.write_text(trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True)["model.gltf"]
                    .decode())  # fmt: skip


def write_corpus(folder: Path = CORPUS) -> list[Path]:
    """Write every corpus mesh (module doc) under ``folder``; returns the files written."""
    import pybullet_data

    out: list[Path] = []
    for sub in ("pybullet", "modelled", "damaged"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    src_root = Path(pybullet_data.getDataPath())
    for src, name in PYBULLET:
        dst = folder / "pybullet" / name
        shutil.copyfile(src_root / src, dst)
        out.append(dst)

    mod = folder / "modelled"
    V, F = ladle()
    write_stl(mod / "ladle.stl", V, F)
    V, F = jug()
    write_ply(mod / "jug.ply", V, F)
    V, F, groups = mallet()
    write_obj(mod / "mallet.obj", V, F, groups)
    write_glb(mod / "scrub_brush.glb", scrub_brush())
    V, F = screwdriver()
    write_stl(mod / "screwdriver.stl", V, F, ascii_=True)
    V, F = dustpan()
    write_obj(mod / "dustpan.obj", V, F)
    V, F = wrench()
    write_stl(mod / "wrench.stl", V, F)
    out += sorted(mod.iterdir())

    dmg = folder / "damaged"
    V, F = hammer_open_rims()
    write_stl(dmg / "hammer_open_rims.stl", V, F)
    V, F = brush_flipped()
    write_stl(dmg / "brush_flipped.stl", V, F, ascii_=True)
    V, F, groups = spoon_duplicated()
    write_obj(dmg / "spoon_duplicated.obj", V, F, groups)
    write_glb(dmg / "cup_inside_out.glb", cup_inside_out())
    V, F, n_new = screwdriver_debris()
    write_ply(dmg / "screwdriver_debris.ply", V, F)
    labels = (SPECS / "screwdriver_vertex_labels.txt").read_text().splitlines()
    (dmg / "screwdriver_debris_vertex_labels.txt").write_text(
        "\n".join(labels + ["handle"] * n_new) + "\n"
    )
    nodes, _ = dustpan_fin()
    _write_gltf_embedded(dmg / "dustpan_fin.gltf", nodes)
    labels = (SPECS / "dustpan_face_labels.txt").read_text().splitlines()
    (dmg / "dustpan_fin_face_labels.txt").write_text("\n".join(labels + ["pan"]) + "\n")
    out += sorted(dmg.iterdir())
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write the corpus (module doc)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=CORPUS)
    args = ap.parse_args(argv)
    files = write_corpus(args.folder)
    size = sum(p.stat().st_size for p in files)
    print(f"make_corpus: {len(files)} files, {size / 1e6:.2f} MB under {args.folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
