"""Mesh files through trimesh: every format, units, up axis, repair, and errors naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects import mesh_io
from taskgrasp_plugins.objects.mesh_spec import load, load_mesh_object

# A 100 x 40 x 20 (file units) bar: x along the tool, a handle half and a head half.
BAR = np.array([0.1, 0.04, 0.02])


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "cache"))


def _bar(scale: float = 1.0) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=BAR * scale)
    m.apply_translation(BAR * scale / 2)
    return m


def _write_spec(folder: Path, mesh: str, **over) -> Path:
    d = {
        "class": "brush",
        "mesh": mesh,
        "collision": "hull",
        "keypoints": {"handle_start": [0.0, 0.02, 0.01], "handle_end": [0.05, 0.02, 0.01]},
        "parts": {"default": "handle"},
        "mass_kg": 0.1,
    }
    d.update(over)
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump({k: v for k, v in d.items() if v is not None}))
    return p


def _export(folder: Path, fmt: str, mesh: trimesh.Trimesh) -> str:
    if fmt == "stl_ascii":
        name = "bar_ascii.stl"
        (folder / name).write_text(trimesh.exchange.stl.export_stl_ascii(mesh))
        return name
    name = f"bar.{fmt}"
    mesh.export(folder / name)
    return name


@pytest.mark.parametrize("fmt", ["stl", "stl_ascii", "ply", "obj", "glb", "gltf"])
def test_every_format_gives_the_same_solid(tmp_path, fmt):
    name = _export(tmp_path, fmt, _bar())
    raw = mesh_io.read_mesh(tmp_path / name)
    rep = mesh_io.repair_watertight(raw.vertices, raw.faces)
    assert len(rep.faces) == 12 and rep.note == ""
    obj = load_mesh_object(spec=str(_write_spec(tmp_path, name)))
    assert np.allclose(np.ptp(obj.vertices_obj, axis=0), BAR, atol=1e-9)
    assert obj.mass_kg == pytest.approx(0.1)
    assert np.allclose(obj.com_obj, BAR / 2, atol=1e-9)


def test_binary_stl_is_binary_and_ascii_is_text(tmp_path):
    b = tmp_path / _export(tmp_path, "stl", _bar())
    a = tmp_path / _export(tmp_path, "stl_ascii", _bar())
    assert not b.read_bytes().startswith(b"solid") and a.read_text().startswith("solid")


def test_units_and_up_axis(tmp_path):
    name = _export(tmp_path, "stl", _bar(scale=1000.0))  # millimetres
    obj = load_mesh_object(spec=str(_write_spec(tmp_path, name, units="mm")))
    assert np.allclose(np.ptp(obj.vertices_obj, axis=0), BAR, atol=1e-9)
    # the same bar standing along the file's y axis: up_axis y lays it with y -> z
    m = trimesh.creation.box(extents=[0.02, 0.1, 0.04])
    name = _export(tmp_path, "ply", m)
    obj = load_mesh_object(spec=str(_write_spec(tmp_path, name, up_axis="y")))
    assert np.allclose(np.ptp(obj.vertices_obj, axis=0), [0.02, 0.04, 0.1], atol=1e-9)
    assert obj.vertices_obj[:, 2].min() == pytest.approx(0.0)


def test_binary_garbage_is_a_config_error_naming_the_file(tmp_path):
    (tmp_path / "scan.stl").write_bytes(b"\xd2\x00\xff" * 40)
    with pytest.raises(
        ConfigError, match=r"spec\.yaml: mesh: mesh file .*scan\.stl: holds no triangles"
    ):
        load_mesh_object(spec=str(_write_spec(tmp_path, "scan.stl")))


@pytest.mark.parametrize(
    ("name", "data", "match"),
    [
        ("cut.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", r"cut\.ply: cannot be read"),
        ("cloud.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
         b"property float y\nproperty float z\nend_header\n0 0 0\n", r"cloud\.ply.*no triangles"),
        ("scan.xyz", b"0 0 0\n", r"unsupported format '\.xyz'"),
        ("bad.glb", b"glTF\x02\x00\x00\x00garbage", r"bad\.glb: cannot be read as GLB"),
    ],
)  # fmt: skip
def test_unreadable_files_raise_config_errors(tmp_path, name, data, match):
    (tmp_path / name).write_bytes(data)
    with pytest.raises(ConfigError, match=match):
        load_mesh_object(spec=str(_write_spec(tmp_path, name)))


def test_repair_closes_a_hole_and_tracks_faces(tmp_path):
    m = _bar()
    V, F = np.asarray(m.vertices), np.asarray(m.faces)[1:]  # one triangle missing
    rep = mesh_io.repair_watertight(V, F)
    assert rep.closed and "closed the holes of 1 component(s) with trimesh's fans" in rep.note
    assert len(rep.faces) == 12  # the 3-edge hole filled by one triangle
    assert np.allclose(trimesh.Trimesh(rep.vertices, rep.faces).volume, np.prod(BAR))
    assert sorted(rep.face_source[:11]) == list(range(11))  # the input's triangles, in order
    # the fill takes the input triangle whose centroid is nearest to its own
    fill = rep.vertices[rep.faces[11]].mean(0)
    nearest = int(np.argmin(np.linalg.norm(V[F].mean(1) - fill, axis=1)))
    assert rep.face_source[11] == nearest


def test_repair_flips_inward_faces_and_splits_a_shared_edge():
    m = _bar()
    rep = mesh_io.repair_watertight(np.asarray(m.vertices), np.asarray(m.faces)[:, ::-1])
    assert "flipped 1 inside-out component(s)" in rep.note
    assert trimesh.Trimesh(rep.vertices, rep.faces).volume == pytest.approx(np.prod(BAR))
    # two tetrahedra sharing the edge 0-1: four triangles on one edge, once a ConfigError
    tet = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, -1.0]])
    tet2 = np.array([[0, 1, 4], [0, 5, 1], [0, 4, 5], [1, 5, 4]])
    rep = mesh_io.repair_watertight(V, np.concatenate([tet, tet2]), Path("x.stl"))
    assert rep.closed and mesh_io._edge_problems(rep.faces) == (0, 0)
    assert mesh_io._signed_volume(rep.vertices, rep.faces) == pytest.approx(2 / 6)


def test_a_sheet_that_cannot_be_closed_is_a_config_error_naming_it():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    with pytest.raises(ConfigError, match=r"x\.stl: cannot be closed: 1 component"):
        mesh_io.repair_watertight(V, np.array([[0, 1, 2], [0, 2, 3]]), Path("x.stl"))


def test_groups_and_materials_are_named(tmp_path):
    lines = [f"v {x} {y} {z}" for x in (0, 0.1) for y in (0, 0.04) for z in (0, 0.02)]
    faces = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    lines.append("g grip")
    lines += [f"f {a} {b} {c} {d}" for a, b, c, d in faces[:3]]
    lines.append("g cap")
    lines += [f"f {a} {b} {c} {d}" for a, b, c, d in faces[3:]]
    (tmp_path / "two.obj").write_text("\n".join(lines) + "\n")
    raw = mesh_io.read_mesh(tmp_path / "two.obj")
    by_name = {n: len(g.faces) for g in raw.groups for n in g.names}
    assert by_name["grip"] == 6 and by_name["cap"] == 6
    assert sorted(np.concatenate([g.faces for g in raw.groups])) == list(range(12))


def test_side_files_change_the_digest(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    d1 = mesh_io.file_digest(tmp_path / "m.obj")
    (tmp_path / "m.mtl").write_text("newmtl blue\n")
    assert mesh_io.file_digest(tmp_path / "m.obj") != d1


def test_repaired_input_is_a_warning(tmp_path):
    m = _bar()
    trimesh.Trimesh(m.vertices, m.faces[1:], process=False).export(tmp_path / "holed.stl")
    loaded = load(_write_spec(tmp_path, "holed.stl"))
    assert any("not watertight, repaired" in w for w in loaded.warnings)
