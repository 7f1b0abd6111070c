"""Writes the shipped example specs and their small meshes (``plugins/objects/specs/``).

``python -m taskgrasp_plugins.objects.example_meshes [FOLDER]`` exports canonical generated
objects the way users' files arrive — in millimetres or centimetres, Y-up, lying diagonally
or tumbled — one per supported format, with a spec that labels its parts the way that format
allows. The files are kilobytes; the specs are what a user copies.

| spec | file | shows |
|---|---|---|
| ``hammer_scan.yaml`` | binary STL, mm, diagonal | slab parts, per-part density, slices |
| ``brush_ascii.yaml`` | ASCII STL, mm, diagonal | oriented boxes, one part's mass + total, V-HACD |
| ``screwdriver_ply.yaml`` | binary PLY, m, tumbled | per-vertex label file, ``pose_offset: auto`` |
| ``spoon_obj.yaml`` | OBJ, cm, diagonal | OBJ groups as parts, ``collision: pieces`` |
| ``cup_glb.yaml`` | GLB, Y-up | materials as parts |
| ``dustpan_gltf.yaml`` | GLTF (embedded buffers), Y-up | per-face label file, explicit ``com`` |
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

Float = NDArray[np.float64]
SPEC_DIR = Path(__file__).with_name("specs")


def _rot_z(deg: float) -> Float:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


Y_UP = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # z-up coordinates -> Y-up (z -> y)


def _fmt(v: Float, nd: int = 2) -> str:
    return "[" + ", ".join(f"{x:.{nd}f}" for x in np.asarray(v, dtype=float)) + "]"


def _place(R: Float, t: Float, unit_m: float) -> Callable[[ArrayLike], Float]:
    """Function mapping object-frame metres to file coordinates: (R p + t) / unit_m."""

    def f(p: ArrayLike) -> Float:
        return (np.asarray(p, dtype=float) @ R.T + t) / unit_m

    return f


def _write_hull_obj(path: Path, hulls: Sequence[Float]) -> None:
    """One OBJ object per convex piece (for ``collision: pieces``)."""
    lines, base = ["# convex collision pieces, one object each"], 1
    for i, h in enumerate(hulls):
        hull = ConvexHull(h)
        lines.append(f"o piece_{i}")
        lines += [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in h]
        for tri in hull.simplices:
            a, b, c = h[tri]
            if np.cross(b - a, c - a) @ (a - h.mean(0)) < 0:
                tri = tri[::-1]
            lines.append("f " + " ".join(str(base + int(k)) for k in tri))
        base += len(h)
    path.write_text("\n".join(lines) + "\n")


def _write_ascii_stl(path: Path, V: Float, F: NDArray[np.int64], name: str) -> None:
    """ASCII STL with 6 significant digits (trimesh writes 17, tripling the size)."""
    out = [f"solid {name}"]
    for a, b, c in V[F]:
        n = np.cross(b - a, c - a)
        n = n / max(np.linalg.norm(n), 1e-30)
        out.append(f"facet normal {n[0]:.4g} {n[1]:.4g} {n[2]:.4g}\n outer loop")
        out += [f"  vertex {x:.6g} {y:.6g} {z:.6g}" for x, y, z in (a, b, c)]
        out.append(" endloop\nendfacet")
    out.append(f"endsolid {name}")
    path.write_text("\n".join(out) + "\n")


def write_examples(folder: Path = SPEC_DIR) -> list[Path]:
    """Write every example mesh and spec into ``folder``; returns the spec paths."""
    import trimesh

    from taskgrasp_plugins.objects import library

    folder.mkdir(parents=True, exist_ok=True)
    specs: list[Path] = []

    # -- binary STL: a user's hammer scan, mm, lying diagonally --------------------------------
    h = library.make_hammer(instance="canonical_0")
    R, t = _rot_z(35.0), np.array([0.12, -0.04, 0.0])
    f = _place(R, t, 0.001)
    trimesh.Trimesh(f(h.vertices_obj), h.faces, process=False).export(folder / "hammer_scan.stl")
    butt = f(h.keypoint("handle_start"))
    along, across = R[:, 0], R[:, 1]
    spec = folder / "hammer_scan.yaml"
    spec.write_text(f"""\
# A user's STL scan of a 330 mm claw hammer (binary STL, millimetres), lying diagonally on the
# scanner table at 35 degrees. Parts are slabs measured along the handle from the butt, and
# across it for the face and the claw; the wooden handle and the steel head have their own
# densities, so the centre of mass sits near the head as in the real tool.
class: hammer
name: claw_hammer_scan
mesh: hammer_scan.stl
units: mm
keypoints:
  handle_start: {_fmt(butt)}
  handle_end: {_fmt(f(h.keypoint("handle_end")))}
  face: {_fmt(f(h.keypoint("face")))}
parts:
  default: handle
  regions:
    - part: handle              # mm along the handle from the butt
      slab:
        origin: &butt {_fmt(butt)}
        direction: &along {_fmt(along, 4)}
        intervals: [[-5, 299]]
    - part: head
      slab: {{origin: *butt, direction: *along, intervals: [[299, 340]]}}
    - part: face                # mm across the handle, toward the face
      slab:
        origin: *butt
        direction: &across {_fmt(across, 4)}
        intervals: [[44, 60]]
    - part: claw
      slab: {{origin: *butt, direction: *across, intervals: [[-80, -19]]}}
part_density_kg_m3: {{handle: 700, head: 7850, face: 7850, claw: 7850}}  # ash, steel
friction: 0.5
# V-HACD (collision: decompose) cuts this hammer into 4 hulls 31 % larger than the solid;
# 12 exact slabs along the handle give 15 pieces 7 % larger, as the generator's are.
collision: slices
slices: 12
""")  # fmt: skip
    specs.append(spec)

    # -- ASCII STL: a hand brush, mm, diagonal; oriented boxes --------------------------------
    b = library.make_brush(instance="canonical_0")
    R, t = _rot_z(-30.0), np.array([0.03, 0.06, 0.0])
    f = _place(R, t, 0.001)
    _write_ascii_stl(folder / "brush_ascii.stl", f(b.vertices_obj), b.faces, "brush")
    yaw = math.radians(-30.0)
    spec = folder / "brush_ascii.yaml"
    spec.write_text(f"""\
# A hand brush as an ASCII STL in millimetres, turned -30 degrees about z. The block and the
# bristles are oriented boxes (centre and rpy of each box in the mesh frame, size in mm). The
# bristles' mass is known (20 g); the rest of mass_kg spreads over the other parts.
class: brush
mesh: brush_ascii.stl
units: mm
keypoints:
  handle_start: {_fmt(f(b.keypoint("handle_start")))}
  handle_end: {_fmt(f(b.keypoint("handle_end")))}
parts:
  default: handle
  regions:
    - part: block               # a box: size in mm, its centre and rpy in the mesh frame
      box:
        size: [130, 50, 18.5]
        pose: {{xyz: {_fmt(f([0.072, 0, 0.0441]))}, rpy: [0, 0, {yaw:.6f}]}}
    - part: bristles
      box:
        size: [130, 50, 35.6]
        pose: {{xyz: {_fmt(f([0.0705, 0, 0.0172]))}, rpy: [0, 0, {yaw:.6f}]}}
mass_kg: 0.18
part_mass_kg: {{bristles: 0.02}}
friction: 0.55
collision: decompose
vhacd: {{resolution: 400000, timeout_s: 60}}
""")  # fmt: skip
    specs.append(spec)

    # -- PLY: a screwdriver tumbled in space, per-vertex labels, auto frame --------------------
    s = library.make_screwdriver(instance="canonical_0")
    from taskgrasp_plugins.objects.regions import rpy_matrix

    R, t = rpy_matrix([0.5, 0.9, -0.6]), np.array([0.2, 0.1, 0.3])
    f = _place(R, t, 1.0)
    # a scan is dense: split each triangle in four, so per-vertex labels resolve the shaft
    Vs, Fs, children = trimesh.remesh.subdivide(s.vertices_obj, s.faces, return_index=True)
    fparts = np.empty(len(Fs), dtype=np.int64)
    for parent, kids in children.items():
        fparts[kids] = s.face_parts[int(parent)]
    trimesh.Trimesh(f(Vs), Fs, process=False).export(folder / "screwdriver.ply")
    vlab = np.zeros(len(Vs), dtype=np.int64)
    for k in range(3):  # a vertex takes the label of the last face listing it
        vlab[Fs[:, k]] = fparts
    (folder / "screwdriver_vertex_labels.txt").write_text(
        "# one part per vertex of screwdriver.ply, in file order\n"
        + "\n".join(s.part_names[i] for i in vlab)
        + "\n"
    )
    spec = folder / "screwdriver_ply.yaml"
    spec.write_text(f"""\
# A screwdriver as a binary PLY in metres, tumbled in space as a scanner might leave it.
# pose_offset: auto turns it into the class's object frame (resting face down, the handle
# axis along x from handle_start toward handle_end). Parts come from a per-vertex label
# file (one part name per vertex, file order). Plastic handle, steel shaft and tip.
class: screwdriver
mesh: screwdriver.ply
pose_offset: auto
keypoints:
  handle_start: {_fmt(f(s.keypoint("handle_start")), 5)}
  handle_end: {_fmt(f(s.keypoint("handle_end")), 5)}
  tip: {_fmt(f(s.keypoint("tip")), 5)}
parts:
  default: handle
  labels: {{file: screwdriver_vertex_labels.txt, per: vertex}}
part_density_kg_m3: {{handle: 1200, shaft: 7850, tip: 7850}}
friction: 0.45
collision: pieces
collision_mesh: screwdriver_collision.obj
""")  # fmt: skip
    _write_hull_obj(folder / "screwdriver_collision.obj", [f(x) for x in s.collision_hulls])
    specs.append(spec)

    # -- OBJ: a spoon in centimetres with groups ---------------------------------------------
    sp = library.make_spoon(instance="canonical_0")
    R, t = _rot_z(60.0), np.array([0.0, 0.0, 0.0])
    f = _place(R, t, 0.01)
    V = f(sp.vertices_obj)
    lines = ["# spoon, centimetres; groups 'handle' and 'bowl'"]
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in V]
    for pi, name in enumerate(sp.part_names):
        lines.append(f"g {name}")
        lines += [f"f {a + 1} {b_ + 1} {c + 1}" for a, b_, c in sp.faces[sp.face_parts == pi]]
    (folder / "spoon.obj").write_text("\n".join(lines) + "\n")
    _write_hull_obj(folder / "spoon_collision.obj", [f(x) for x in sp.collision_hulls])
    spec = folder / "spoon_obj.yaml"
    spec.write_text(f"""\
# A table spoon as an OBJ in centimetres, turned 60 degrees; its groups ('g handle',
# 'g bowl') are the parts. The collision model is one convex piece per object of
# spoon_collision.obj (collision: pieces), in the same units and frame as the mesh.
class: spoon
mesh: spoon.obj
units: cm
keypoints:
  handle_start: {_fmt(f(sp.keypoint("handle_start")), 3)}
  handle_end: {_fmt(f(sp.keypoint("handle_end")), 3)}
  tip: {_fmt(f(sp.keypoint("tip")), 3)}
parts:
  default: handle
  groups: {{handle: handle, bowl: bowl}}
mass_kg: {sp.mass_kg:.3f}
friction: 0.35
collision: pieces
collision_mesh: spoon_collision.obj
""")  # fmt: skip
    specs.append(spec)

    # -- GLB: a mug, Y-up, materials as parts -------------------------------------------------
    c = library.make_cup(instance="canonical_0")
    f = _place(Y_UP, np.zeros(3), 1.0)
    scene = trimesh.Scene()
    mats = {"body": "ceramic_glaze", "rim": "rim_glaze", "cup_handle": "handle_glaze"}
    for pi, name in enumerate(c.part_names):
        sub = trimesh.Trimesh(f(c.vertices_obj), c.faces[c.face_parts == pi], process=False)
        sub.remove_unreferenced_vertices()
        rgba = [int(255 * x) for x in c.part_rgba[pi]]
        sub.visual = trimesh.visual.TextureVisuals(
            material=trimesh.visual.material.PBRMaterial(name=mats[name], baseColorFactor=rgba)
        )
        scene.add_geometry(sub, node_name=f"mug_{name}", geom_name=f"mug_{name}")
    scene.export(folder / "cup.glb")
    _write_hull_obj(folder / "cup_collision.obj", [f(x) for x in c.collision_hulls])
    spec = folder / "cup_glb.yaml"
    spec.write_text(f"""\
# A mug as a GLB (glTF binary), metres, Y up as glTF files are. Each glaze is a material;
# the materials are the parts (node or mesh names would do as well).
class: cup
name: mug_glb
mesh: cup.glb
up_axis: y
keypoints:
  top: {_fmt(f(c.keypoint("top")), 4)}
  bottom: {_fmt(f(c.keypoint("bottom")), 4)}
  handle: {_fmt(f(c.keypoint("handle")), 4)}
parts:
  default: body
  groups: {{rim_glaze: rim, handle_glaze: cup_handle}}
mass_kg: 0.369
friction: 0.5
collision: pieces
collision_mesh: cup_collision.obj
""")  # fmt: skip
    specs.append(spec)

    # -- GLTF: a dustpan, Y-up, embedded buffers, per-face labels -----------------------------
    d = library.make_dustpan(instance="canonical_0")
    f = _place(Y_UP, np.zeros(3), 1.0)
    from trimesh.exchange.gltf import export_gltf

    files = export_gltf(
        trimesh.Scene(trimesh.Trimesh(f(d.vertices_obj), d.faces, process=False)),
        embed_buffers=True,
    )
    (folder / "dustpan.gltf").write_bytes(files["model.gltf"])
    (folder / "dustpan_face_labels.txt").write_text(
        "# one part per triangle of dustpan.gltf, in file order\n"
        + "\n".join(d.part_names[i] for i in d.face_parts)
        + "\n"
    )
    _write_hull_obj(folder / "dustpan_collision.obj", [f(x) for x in d.collision_hulls])
    spec = folder / "dustpan_gltf.yaml"
    spec.write_text(f"""\
# A dustpan as a GLTF with its buffers embedded, metres, Y up. Parts come from a per-face
# label file (one part name per triangle, file order); the centre of mass was measured
# (balanced on an edge) and is given explicitly, in the mesh frame.
class: dustpan
mesh: dustpan.gltf
up_axis: y
keypoints:
  handle_start: {_fmt(f(d.keypoint("handle_start")), 4)}
  handle_end: {_fmt(f(d.keypoint("handle_end")), 4)}
parts:
  default: pan
  labels: {{file: dustpan_face_labels.txt, per: face}}
mass_kg: 0.246
com: {_fmt(f(d.com_obj), 4)}
friction: 0.4
collision: pieces
collision_mesh: dustpan_collision.obj
""")  # fmt: skip
    specs.append(spec)
    return specs


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: write the examples."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, nargs="?", default=SPEC_DIR)
    args = ap.parse_args(argv)
    for p in write_examples(args.folder):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
