"""Parts that follow the object: oriented boxes, slabs, label files, groups; the warnings."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects.mesh_spec import load

YAW = math.radians(30.0)
AXIS = np.array([math.cos(YAW), math.sin(YAW), 0.0])


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "cache"))


def _diagonal_bar(folder: Path) -> trimesh.Trimesh:
    """A 200 x 20 x 20 mm bar, finely split along its length, lying at 30 degrees, in mm."""
    m = trimesh.creation.box(extents=[200, 20, 20])
    m = m.subdivide_to_size(5.0)
    m.apply_translation([100, 0, 10])
    m.apply_transform(trimesh.transformations.rotation_matrix(YAW, [0, 0, 1]))
    m.export(folder / "bar.stl")
    return m


def _spec(folder: Path, **over) -> Path:
    d = {
        "class": "hammer",
        "mesh": "bar.stl",
        "units": "mm",
        "collision": "hull",
        "keypoints": {
            "handle_start": (AXIS * 0).tolist(),
            "handle_end": (AXIS * 150 + [0, 0, 10]).tolist(),
            "face": (AXIS * 190 + [0, 0, 10]).tolist(),
        },
        "parts": {"default": "handle"},
        "mass_kg": 0.5,
    }
    d.update(over)
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_slab_labels_along_a_diagonal_axis(tmp_path):
    bar = _diagonal_bar(tmp_path)
    parts = {"default": "handle", "regions": [
        {"part": "head", "slab": {"origin": [0, 0, 0], "direction": AXIS.tolist(),
                                  "intervals": [[160, 201]]}},
    ]}  # fmt: skip
    obj = load(_spec(tmp_path, parts=parts)).model
    s_mm = bar.triangles_center @ AXIS
    head = obj.part_names.index("head")
    assert len(obj.faces) == len(bar.faces)
    np.testing.assert_array_equal(obj.face_parts == head, s_mm >= 160)
    assert 0 < (s_mm >= 160).sum() < len(s_mm)


def test_oriented_box_follows_the_object_where_an_axis_aligned_one_cannot(tmp_path):
    bar = _diagonal_bar(tmp_path)
    centre = (AXIS * 180 + [0, 0, 10]).tolist()
    box = {"size": [40.5, 21, 21], "pose": {"xyz": centre, "rpy": [0, 0, YAW]}}
    parts = {"default": "handle", "regions": [{"part": "head", "box": box}]}
    obj = load(_spec(tmp_path, parts=parts)).model
    want = bar.triangles_center @ AXIS >= 160 - 1e-6
    np.testing.assert_array_equal(obj.face_parts == obj.part_names.index("head"), want)
    # the axis-aligned box around the same end also catches handle triangles
    head_pts = np.asarray(bar.vertices)[np.asarray(bar.vertices) @ AXIS >= 160 - 1e-6]
    aabb = {"min": head_pts.min(0).tolist(), "max": head_pts.max(0).tolist()}
    parts = {"default": "handle", "regions": [{"part": "head", "box": aabb}]}
    obj2 = load(_spec(tmp_path, parts=parts)).model
    assert ((obj2.face_parts == obj2.part_names.index("head")) & ~want).any()


def test_label_files_per_face_and_per_vertex(tmp_path):
    bar = _diagonal_bar(tmp_path)
    s_mm = bar.triangles_center @ AXIS
    names = ["head" if s >= 160 else "handle" for s in s_mm]
    (tmp_path / "faces.txt").write_text("# labels\n" + "\n".join(names) + "\n")
    parts = {"default": "handle", "labels": {"file": "faces.txt", "per": "face"}}
    obj = load(_spec(tmp_path, parts=parts)).model
    np.testing.assert_array_equal(obj.face_parts == obj.part_names.index("head"), s_mm >= 160)
    # per vertex (STL vertices are per corner): the same rule by the corners' positions
    raw_v = np.asarray(bar.vertices)[np.asarray(bar.faces)].reshape(-1, 3)
    vnames = ["1" if p @ AXIS >= 158 else "0" for p in raw_v]  # indices work too
    (tmp_path / "verts.txt").write_text("\n".join(vnames) + "\n")
    parts = {"default": "handle", "labels": {"file": "verts.txt", "per": "vertex"}}
    obj = load(_spec(tmp_path, parts=parts)).model
    corners = (raw_v @ AXIS >= 158).reshape(-1, 3).sum(1) >= 2
    np.testing.assert_array_equal(obj.face_parts == obj.part_names.index("head"), corners)


def test_label_file_with_the_wrong_count_names_the_file(tmp_path):
    _diagonal_bar(tmp_path)
    (tmp_path / "few.txt").write_text("handle\nhead\n")
    parts = {"default": "handle", "labels": {"file": "few.txt"}}
    with pytest.raises(ConfigError, match=r"few\.txt has 2 labels, the mesh has \d+ faces"):
        load(_spec(tmp_path, parts=parts))
    (tmp_path / "bad.txt").write_text("blade\n")
    with pytest.raises(ConfigError, match=r"line 1: 'blade' is not a part"):
        from taskgrasp_plugins.objects.regions import read_label_file

        def err(m):
            return ConfigError(m)

        read_label_file(err, tmp_path / "bad.txt", 1, "faces", ["handle", "head"])


def test_unknown_group_lists_the_mesh_groups(tmp_path):
    _diagonal_bar(tmp_path)
    parts = {"default": "handle", "groups": {"steel": "head"}}
    with pytest.raises(ConfigError, match=r"parts\.groups\.steel: the mesh has no group.*bar\.stl"):
        load(_spec(tmp_path, parts=parts))


@pytest.mark.parametrize(
    ("region", "match"),
    [
        ({"part": "head", "slab": {"origin": [0, 0, 0], "direction": [0, 0, 0],
                                   "intervals": [[0, 1]]}}, "direction: must not be zero"),
        ({"part": "head", "slab": {"origin": [0, 0, 0], "direction": [1, 0, 0],
                                   "intervals": [[2, 1]]}}, r"intervals\[0\]: 'to' 1.0 is below"),
        ({"part": "head", "box": {"size": [1, 1, -1]}}, "box.size: expected positive"),
        ({"part": "head", "box": {"min": [0, 0, 0], "max": [1, 1, 1]}, "sphere": {}},
         "exactly one of"),
        ({"part": "blade", "box": {"size": [1, 1, 1]}}, "'blade' is not a hammer part"),
    ],
)  # fmt: skip
def test_region_errors_name_the_key(tmp_path, region, match):
    _diagonal_bar(tmp_path)
    with pytest.raises(ConfigError, match=r"parts\.regions\[0\].*" + match):
        load(_spec(tmp_path, parts={"default": "handle", "regions": [region]}))


def test_warnings_empty_region_keypoint_off_surface_com_outside(tmp_path):
    _diagonal_bar(tmp_path)
    far = {"part": "head", "sphere": {"center": [900, 900, 900], "radius": 5}}
    kps = {
        "handle_start": [0, 0, 10],
        "handle_end": (AXIS * 150 + [0, 0, 10]).tolist(),
        "face": (AXIS * 190 + [0, 0, 60]).tolist(),
    }  # 40 mm above the top face
    spec = _spec(tmp_path, parts={"default": "handle", "regions": [far]}, keypoints=kps,
                 com=(AXIS * 100 + [0, 80, 10]).tolist())  # fmt: skip
    w = load(spec).warnings
    assert any(s.startswith("parts.regions[0]: catches no triangle") for s in w)
    assert any(s.startswith("keypoints.face: 40.0 mm outside") for s in w)
    assert not any("handle_start" in s for s in w)  # on the end face: not off the surface
    assert any("centre of mass" in s and "outside the support" in s for s in w)
    spec = _spec(tmp_path, keypoints=kps, off_surface_keypoints=["face"])
    assert load(spec).warnings == ()


def test_cup_top_is_documented_off_surface():
    from taskgrasp_plugins.objects.library import SPEC_DIR

    loaded = load(SPEC_DIR / "cup_glb.yaml")
    top = loaded.model.keypoint("top")
    assert top[2] > loaded.model.vertices_obj[:, 2].max() - 1e-3  # at rim height, in the air
    assert not any("keypoints.top" in s for s in loaded.warnings)
