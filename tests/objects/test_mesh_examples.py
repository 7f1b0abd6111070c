"""The shipped example specs (one per format), names, the frame helper and the check command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from taskgrasp_plugins.objects import check, library
from taskgrasp_plugins.objects.library import SPEC_DIR
from taskgrasp_plugins.objects.mesh_io import mesh_format
from taskgrasp_plugins.objects.mesh_spec import load, load_mesh_object

EXAMPLES = {
    "hammer_scan.yaml": "hammer",
    "brush_ascii.yaml": "brush",
    "screwdriver_ply.yaml": "screwdriver",
    "spoon_obj.yaml": "spoon",
    "cup_glb.yaml": "cup",
    "dustpan_gltf.yaml": "dustpan",
}


@pytest.fixture(scope="module")
def examples(tmp_path_factory):
    """{spec name: LoadedMesh}, loaded once through a private cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("TASKGRASP_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    try:
        yield {name: load(SPEC_DIR / name) for name in EXAMPLES}
    finally:
        mp.undo()


def test_one_example_per_supported_format(examples):
    formats = set()
    for name in EXAMPLES:
        mesh = SPEC_DIR / yaml.safe_load((SPEC_DIR / name).read_text())["mesh"]
        fmt = mesh_format(mesh)
        if fmt == "stl":
            fmt = "stl_ascii" if mesh.read_bytes()[:5] == b"solid" else "stl_binary"
        formats.add(fmt)
    assert formats == {"stl_binary", "stl_ascii", "ply", "obj", "glb", "gltf"}
    total = sum(p.stat().st_size for p in SPEC_DIR.iterdir() if p.is_file())
    assert total < 1.5e6


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_matches_the_generated_object(examples, name):
    loaded = examples[name]
    gen = library.generated_classes()[EXAMPLES[name]](instance="canonical_0")
    m = loaded.model
    assert m.class_name == gen.class_name
    assert loaded.warnings == ()
    # same size in the object frame, up to the turn about z of the diagonal ones
    dims = lambda o: np.sort(np.ptp(o.vertices_obj, axis=0)[:2])  # noqa: E731
    if name in ("cup_glb.yaml", "dustpan_gltf.yaml", "screwdriver_ply.yaml"):
        assert np.allclose(dims(m), dims(gen), atol=2e-3)
    if name != "screwdriver_ply.yaml":  # auto frame: it may rest on another flute
        height = np.ptp(gen.vertices_obj[:, 2])
        assert np.ptp(m.vertices_obj[:, 2]) == pytest.approx(height, abs=2e-3)
    assert m.mass_kg == pytest.approx(gen.mass_kg, rel=0.12)

    # parts: the share of the surface per part is the generator's, within a few percent
    def share(o):
        area = np.linalg.norm(np.cross(*(o.vertices_obj[o.faces[:, k]] - o.vertices_obj[
            o.faces[:, 0]] for k in (1, 2))), axis=1)  # fmt: skip
        return (
            np.array([area[o.face_parts == i].sum() for i in range(len(o.part_names))]) / area.sum()
        )

    # per-vertex labels of a coarse mesh lose part of the thin shaft to its neighbours
    assert np.abs(share(m) - share(gen)).max() < (0.09 if name == "screwdriver_ply.yaml" else 0.03)


def test_auto_frame_puts_the_tumbled_screwdriver_in_the_class_frame(examples):
    m = examples["screwdriver_ply.yaml"].model
    x = m.keypoint("handle_end") - m.keypoint("handle_start")
    assert x[0] > 0.09 and abs(x[1]) < 0.005  # handle along +x
    from taskgrasp_plugins.objects.resting import drop_test

    r = drop_test(m)
    assert r.at_rest and r.tilt_rad < 0.05


def test_frame_command_prints_the_auto_pose(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    assert check.main(["frame", str(SPEC_DIR / "screwdriver_ply.yaml")]) == 0
    line = capsys.readouterr().out.strip()
    frozen = yaml.safe_load(line)["pose_offset"]
    spec = yaml.safe_load((SPEC_DIR / "screwdriver_ply.yaml").read_text())
    spec["pose_offset"] = frozen
    for key in ("mesh", "collision_mesh"):
        spec[key] = str(SPEC_DIR / spec[key])
    spec["parts"]["labels"]["file"] = str(SPEC_DIR / spec["parts"]["labels"]["file"])
    (tmp_path / "frozen.yaml").write_text(yaml.safe_dump(spec))
    a = load_mesh_object(spec=str(SPEC_DIR / "screwdriver_ply.yaml")).vertices_obj
    b = load_mesh_object(spec=str(tmp_path / "frozen.yaml")).vertices_obj
    assert np.allclose(a, b, atol=1e-5)


def test_spec_name_is_the_instance_unless_set(tmp_path):
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, unpack, with_default_selection
    from taskgrasp_core.pipeline import object_kwargs

    spec = str(SPEC_DIR / "cup_glb.yaml")
    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        for extra, want in (([], "mug_glb"), (["object.instance=my_mug"], "my_mug")):
            overrides = with_default_selection(["object=mesh", f"object.spec={spec}", *extra])
            cfg = compose(config_name="config", overrides=overrides)
            settings = unpack(cfg)
            kwargs = object_kwargs(library.load_mesh_object, settings, 1.0)
            assert library.load_mesh_object(**kwargs).instance == want


def test_check_command_reports_and_draws(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    good = SPEC_DIR / "hammer_scan.yaml"
    bad = tmp_path / "bad.yaml"
    spec = yaml.safe_load(good.read_text())
    spec["mesh"] = str(SPEC_DIR / spec["mesh"])
    spec["parts"]["regions"].append(
        {"part": "peen", "sphere": {"center": [5000, 0, 0], "radius": 1}}
    )
    bad.write_text(yaml.safe_dump(spec))
    out = tmp_path / "sheet.png"
    assert check.main(["check", str(good), str(bad), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.count("drop test: rests") == 2
    assert "warning: parts.regions[4]: catches no triangle" in text
    assert "hammer / claw_hammer_scan" in text and "handle 1188" in text
    import cv2

    sheet = cv2.imread(str(out))
    assert sheet is not None and sheet.shape[1] == 2 * 360
    # not a spec: the config-error status
    broken = tmp_path / "broken.yaml"
    broken.write_text("class: hammer\n")
    assert check.main(["check", str(broken), "--no-sheet"]) == 2
    assert "missing required key(s)" in capsys.readouterr().out


def test_check_fails_an_object_that_does_not_rest(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    spec = yaml.safe_load((SPEC_DIR / "cup_glb.yaml").read_text())
    for key in ("mesh", "collision_mesh"):
        spec[key] = str(SPEC_DIR / spec[key])
    spec["pose_offset"] = {"rpy": [1.2, 0, 0]}  # tipped over on its rim: it falls
    (tmp_path / "tipped.yaml").write_text(yaml.safe_dump(spec))
    from taskgrasp_plugins.objects import resting

    real = resting.drop_test
    short = []

    def drop_briefly(obj):
        short.append(real(obj, duration_s=0.1))  # caught falling
        return short[-1]

    monkeypatch.setattr(resting, "drop_test", drop_briefly)
    assert check.main(["check", str(tmp_path / "tipped.yaml"), "--no-sheet"]) == 1
    text = capsys.readouterr().out
    assert "does NOT rest" in text and "outside the support" in text
    assert short[0].tilt_rad > 0.05


def test_examples_are_reproducible(tmp_path):
    """The generator writes the same specs as shipped (meshes are checked by loading)."""
    from taskgrasp_plugins.objects.example_meshes import write_examples

    for p in write_examples(tmp_path):
        assert p.read_text() == (SPEC_DIR / p.name).read_text(), p.name
    assert {p.name for p in Path(tmp_path).iterdir()} <= {p.name for p in SPEC_DIR.iterdir()}
