"""The mesh corpus (tests/data/corpus): every mesh loads through the real path, or fails
with a ConfigError naming the file and the defect, never a raw exception; the two crashes
of the hand-written repair; face_source through the repair; the convex fallback."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects import library, mesh_io
from taskgrasp_plugins.objects.mesh_spec import load

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "data" / "corpus"
MANIFEST = yaml.safe_load((CORPUS / "corpus.yaml").read_text())["meshes"]
sys.path.insert(0, str(ROOT / "tools"))
import make_corpus  # noqa: E402  (tools/ is not a package)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "cache"))


def _path(name: str, tmp_path: Path) -> Path:
    entry = MANIFEST[name]
    if entry["file"] == "generated":
        return make_corpus.subdivided_hammer(tmp_path / f"{name}.stl")
    return CORPUS / entry["file"]


def _volume(V: np.ndarray, F: np.ndarray) -> float:
    return float(trimesh.Trimesh(V, F, process=False).volume)


def _reference_volume(name: str, path: Path) -> float | None:
    ref = MANIFEST[name]["reference"]
    if ref is None:
        return None
    src = path if ref == "self" else (CORPUS / ref).resolve()
    return _volume(*_closed_arrays(src))


def _closed_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    raw = mesh_io.read_mesh(path)
    rep = mesh_io.repair_watertight(raw.vertices, raw.faces, path)
    return rep.vertices, rep.faces


def test_the_corpus_is_large_small_and_made_elsewhere():
    files = [e for e in MANIFEST.values() if e["file"] != "generated"]
    foreign = [e for e in files if not e["file"].startswith("damaged/")]
    assert len(foreign) >= 20  # from pybullet_data or modelled by hand, no generator's
    assert all((CORPUS / e["file"]).is_file() for e in files)
    size = sum(p.stat().st_size for p in CORPUS.rglob("*") if p.is_file())
    assert size < 4e6
    assert {e["expect"] for e in MANIFEST.values()} == {"closed", "fallback", "error"}


@pytest.mark.parametrize("name", sorted(MANIFEST))
def test_every_corpus_mesh_loads_or_fails_with_a_config_error(name, tmp_path):
    """read_mesh + repair + fallback (``mesh_io.read_solid``) as corpus.yaml expects: a closed
    solid with the reference volume, a convex stand-in with a warning naming the file, or a
    ConfigError naming the file and the defect."""
    entry = MANIFEST[name]
    path = _path(name, tmp_path)
    if entry["expect"] == "error":
        with pytest.raises(ConfigError, match=rf"mesh file .*{path.name}: {entry['error']}"):
            mesh_io.read_solid(path)
        return
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solid = mesh_io.read_solid(path)
    fell_back = [w for w in caught if issubclass(w.category, mesh_io.MeshRepairWarning)]
    assert mesh_io._edge_problems(solid.faces) == (0, 0)
    assert _volume(solid.vertices, solid.faces) > 0
    assert np.all(solid.repaired.face_source >= 0)
    assert np.all(solid.repaired.face_source < len(mesh_io.read_mesh(path).faces))
    if entry["expect"] == "closed":
        assert solid.repaired.closed and solid.stand_in == "" and not fell_back
        ref = _reference_volume(name, path)
        if ref is not None:
            assert _volume(solid.vertices, solid.faces) == pytest.approx(ref, rel=0.01)
    else:
        assert not solid.repaired.closed and solid.stand_in == "convex hull"
        assert len(fell_back) == 1
        msg = str(fell_back[0].message)
        assert str(path) in msg and "cannot be closed" in msg and "convex hull" in msg


SPECS = sorted(n for n, e in MANIFEST.items() if e["spec"])


@pytest.mark.parametrize("name", SPECS)
def test_every_corpus_spec_loads_through_mesh_spec(name):
    entry = MANIFEST[name]
    loaded = load(CORPUS / entry["spec"])
    m = loaded.model
    assert m.class_name == yaml.safe_load((CORPUS / entry["spec"]).read_text())["class"]
    assert mesh_io._edge_problems(m.faces) == (0, 0)
    assert m.mass_kg > 0 and np.all(np.linalg.eigvalsh(m.inertia_obj) > 0)
    assert len(m.collision_hulls) >= 1
    # annotated keypoints lie on or in the material (the cup's top is meant to be off it)
    assert not [w for w in loaded.warnings if "outside the surface" in w]
    assert not [w for w in loaded.warnings if "catches no triangle" in w]
    # every part the spec names is on the mesh
    named = set(yaml.safe_load((CORPUS / entry["spec"]).read_text())["parts"].get("groups", {})
                .values())  # fmt: skip
    assert named <= {m.part_names[i] for i in np.unique(m.face_parts)}


@pytest.mark.parametrize(
    ("damaged", "shipped"),
    [
        ("spoon_duplicated.yaml", "spoon_obj.yaml"),  # labels from OBJ groups
        ("dustpan_fin.yaml", "dustpan_gltf.yaml"),  # labels from a per-face file
        ("cup_inside_out.yaml", "cup_glb.yaml"),  # labels from GLB materials
        ("hammer_open_rims.yaml", "hammer_scan.yaml"),  # labels from slabs
    ],
)
def test_face_source_keeps_the_parts_through_the_repair(damaged, shipped):
    """A damaged copy loads with the parts of the shipped example it came from: the
    repair's face_source carries the file's labels (groups, label files) to its triangles."""
    a = load(CORPUS / "specs" / damaged).model
    b = load(ROOT / "plugins" / "objects" / "specs" / shipped).model

    def part_areas(m):
        tri = m.vertices_obj[m.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        return np.bincount(m.face_parts, weights=area, minlength=len(m.part_names))

    np.testing.assert_allclose(part_areas(a), part_areas(b), rtol=0.01, atol=1e-6)
    assert a.mass_kg == pytest.approx(b.mass_kg, rel=0.01)
    np.testing.assert_allclose(a.com_obj, b.com_obj, atol=1e-3)


# --------------------------------------------------------------------------------------------
# The two crashes of the hand-written repair (KeyError: (7028, 7025))
# --------------------------------------------------------------------------------------------


def _cylinder() -> tuple[np.ndarray, np.ndarray, float]:
    c = trimesh.creation.cylinder(radius=0.02, height=0.1, sections=16)
    return np.asarray(c.vertices), np.asarray(c.faces), float(c.volume)


def test_a_stray_triangle_on_an_edge_of_a_closed_cylinder_is_removed():
    """Three triangles on one edge: the old half-edge walk ran off the fin's open chain."""
    V, F, vol = _cylinder()
    a, b = F[0, 0], F[0, 1]
    V2 = np.vstack([V, (V[a] + V[b]) / 2 + [0.03, 0.0, 0.0]])
    for fin in ([b, a, len(V)], [a, b, len(V)]):
        rep = mesh_io.repair_watertight(V2, np.vstack([F, fin]), Path("cyl.stl"))
        assert rep.closed and mesh_io._edge_problems(rep.faces) == (0, 0)
        assert _volume(rep.vertices, rep.faces) == pytest.approx(vol, rel=1e-9)
        assert len(F) not in rep.face_source  # the fin is gone
        assert sorted(set(rep.face_source)) == list(range(len(F)))  # nothing else is


def test_an_open_mesh_whose_boundary_chain_does_not_close_is_closed():
    """An open-topped cup (a rim loop) with a flap hung on a wall edge: its boundary is the
    rim loop plus an open chain (the flap's two free edges), which the old walk could not
    close (KeyError). The repair fills the rim and cuts the flap off."""
    V, F, vol = _cylinder()
    top = trimesh.Trimesh(V, F, process=False).face_normals[:, 2] > 0.9
    cup = F[~top]
    wall = int(np.flatnonzero(np.abs(trimesh.Trimesh(V, cup, process=False).face_normals[:, 2])
                              < 0.1)[0])  # fmt: skip
    a, b = cup[wall, 0], cup[wall, 1]
    V2 = np.vstack([V, (V[a] + V[b]) / 2 + [0.0, 0.0, 0.0] + 0.01 * np.array([1.0, 1.0, 0.0])])
    F2 = np.vstack([cup, [a, b, len(V)]])
    rep = mesh_io.repair_watertight(V2, F2, Path("open.stl"))
    assert rep.closed and mesh_io._edge_problems(rep.faces) == (0, 0)
    # the filled top is the cylinder's (a planar rim: any fill gives the same volume)
    assert _volume(rep.vertices, rep.faces) == pytest.approx(vol, rel=1e-6)
    assert np.all(rep.face_source < len(cup))  # the flap gives no triangle its label
    assert sorted(set(rep.face_source)) == list(range(len(cup)))


def test_real_files_that_crashed_now_repair():
    for name in ("lego", "hokuyo", "dustpan_fin"):  # KeyError before
        path = CORPUS / MANIFEST[name]["file"]
        raw = mesh_io.read_mesh(path)
        rep = mesh_io.repair_watertight(raw.vertices, raw.faces, path)
        assert mesh_io._edge_problems(rep.faces) == (0, 0)


def test_overlapping_bodies_are_united_not_summed():
    a = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    b = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    b.apply_translation([0.05, 0.0, 0.0])
    V = np.vstack([a.vertices, b.vertices])
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    rep = mesh_io.repair_watertight(V, F)
    assert "united 2 overlapping components" in rep.note
    assert _volume(rep.vertices, rep.faces) == pytest.approx(0.15 * 0.1 * 0.1)
    # each output triangle keeps the body it came from
    c = rep.vertices[rep.faces].mean(1)
    assert np.all(rep.face_source[c[:, 0] < -0.049] < 12)
    assert np.all(rep.face_source[c[:, 0] > 0.099] >= 12)


# --------------------------------------------------------------------------------------------
# The fallback through a spec
# --------------------------------------------------------------------------------------------


def _unclosable_spec(tmp_path: Path, collision: str, **over) -> Path:
    d = {
        "class": "brush",
        "mesh": str(CORPUS / MANIFEST["panda_link6_collision"]["file"]),
        "collision": collision,
        "keypoints": {"handle_start": [0.0, 0.0, 0.0], "handle_end": [0.05, 0.0, 0.0]},
        "parts": {"default": "handle"},
        "mass_kg": 0.5,
    }
    d.update(over)
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize(("collision", "pieces"), [("hull", 1), ("slices", 1), ("pieces", 17)])
def test_a_mesh_that_cannot_be_closed_loads_from_its_convex_pieces(tmp_path, collision, pieces):
    loaded = load(_unclosable_spec(tmp_path, collision))
    m = loaded.model
    assert len(m.collision_hulls) == pieces
    assert m.mass_kg == pytest.approx(0.5)
    fb = [w for w in loaded.warnings if "cannot be closed" in w]
    assert len(fb) == 1 and "panda_link6_collision.obj" in fb[0]
    assert f"union of its {pieces} convex collision piece(s)" in fb[0]
    # the COM is the stand-in solid's, inside the collision pieces' bounds
    lo = np.min([h.min(0) for h in m.collision_hulls], axis=0)
    hi = np.max([h.max(0) for h in m.collision_hulls], axis=0)
    assert np.all(m.com_obj > lo) and np.all(m.com_obj < hi)


def test_a_fallback_with_part_densities_labels_cells_by_the_open_surface(tmp_path):
    regions = [{"part": "block", "box": {"min": [0.04, -1.0, -1.0], "max": [1.0, 1.0, 1.0]}}]
    spec = _unclosable_spec(
        tmp_path, "hull", mass_kg=None, parts={"default": "handle", "regions": regions},
        part_density_kg_m3={"handle": 1000, "block": 3000, "bristles": 1000},
    )  # fmt: skip
    spec.write_text(yaml.safe_dump({k: v for k, v in yaml.safe_load(spec.read_text()).items()
                                    if v is not None}))  # fmt: skip
    loaded = load(spec)
    pm = loaded.part_mass_kg
    assert pm["block"] > 0 and pm["handle"] > 0
    assert sum(pm.values()) == pytest.approx(loaded.model.mass_kg, rel=1e-6)


def test_a_flat_sheet_is_a_config_error_naming_the_file_and_the_defect(tmp_path):
    spec = _unclosable_spec(tmp_path, "hull", mesh=str(CORPUS / "pybullet" / "cloth.obj"))
    with pytest.raises(ConfigError, match=r"cloth\.obj: cannot be closed: 1 component.*convex "
                       r"hull encloses no volume"):  # fmt: skip
        load(spec)


# --------------------------------------------------------------------------------------------
# What must not change
# --------------------------------------------------------------------------------------------


def test_generated_objects_never_pass_through_the_repair(monkeypatch):
    """The generators build closed meshes with manifold3d and never call the repair, so the
    library repair cannot change them (docs/objects.md: hashes identical before and after)."""

    def refuse(*args, **kwargs):
        raise AssertionError("a generator called the mesh repair")

    monkeypatch.setattr(mesh_io, "repair_mesh", refuse)
    monkeypatch.setattr(mesh_io, "repair_watertight", refuse)
    for cls in ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon"):
        for inst in (*library.canonical_instances(cls), "random"):
            obj = getattr(library, f"make_{cls}")(instance=inst, seed=3)
            assert mesh_io._edge_problems(np.asarray(obj.faces)) == (0, 0)


def test_make_corpus_rewrites_the_same_files(tmp_path):
    make_corpus.write_corpus(tmp_path)
    for sub in ("modelled", "damaged"):
        for p in sorted((CORPUS / sub).iterdir()):
            assert (tmp_path / sub / p.name).read_bytes() == p.read_bytes(), p.name
