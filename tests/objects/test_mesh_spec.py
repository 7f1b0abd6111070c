"""External mesh specs: validation errors name the field or file; the mug loads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects.library import SPEC_DIR
from taskgrasp_plugins.objects.mesh_spec import load_mesh_object, load_spec

BOX_OBJ = "\n".join(
    [f"v {x} {y} {z}" for x in (0, 0.1) for y in (0, 0.05) for z in (0, 0.02)]
    + ["f 1 2 4 3", "f 5 7 8 6", "f 1 5 6 2", "f 3 4 8 7", "f 1 3 7 5", "f 2 6 8 4"]
)


def _spec(tmp_path: Path, **over) -> Path:
    (tmp_path / "box.obj").write_text(BOX_OBJ)
    d = {
        "class": "brush",
        "mesh": "box.obj",
        "collision": "hull",
        "keypoints": {"handle_start": [0.0, 0.025, 0.01], "handle_end": [0.05, 0.025, 0.01]},
        "parts": {"default": "handle", "regions": [{"part": "bristles",
                                                    "box": {"min": [0.06, -1, -1],
                                                            "max": [1, 1, 1]}}]},
        "mass_kg": 0.1,
    }  # fmt: skip
    d.update(over)
    d = {k: v for k, v in d.items() if v is not None}
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_box_spec_loads(tmp_path):
    obj = load_mesh_object(spec=str(_spec(tmp_path)))
    assert obj.class_name == "brush" and obj.mass_kg == pytest.approx(0.1)
    assert set(obj.part_names[i] for i in obj.face_parts) == {"handle", "bristles"}


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"mesh": "missing.obj"}, "mesh: file not found"),
        ({"class": "teapot"}, "class: unknown class 'teapot'"),
        ({"keypoints": {"top": [0, 0, 0]}}, "keypoints: class brush needs exactly"),
        ({"mass_kg": None}, "no mass given: set mass_kg, density_kg_m3"),
        ({"parts": None}, r"missing required key\(s\) \['parts'\]"),
        ({"units": "furlong"}, r"units: expected one of \['m', 'cm', 'mm', 'in'\]"),
        ({"up_axis": "w"}, "up_axis: expected one of"),
        ({"pose_offset": "sideways"}, r"pose_offset \(or 'auto'\)"),
        ({"off_surface_keypoints": ["top"]}, "off_surface_keypoints: expected a list of"),
        ({"cache_dir": 3}, "cache_dir: expected a folder path or 'off'"),
        ({"mesh": "box.dae"}, r"mesh: .*unsupported format '\.dae'"),
        ({"mass_kg": "heavy"}, "mass_kg: expected a number"),
        ({"scale": [1]}, "scale: expected a number"),
        ({"pose_offset": {"xyz": [0, 0]}}, "pose_offset.xyz: expected a list of 3"),
        ({"parts": {"default": "blade"}}, "parts.default: 'blade' is not a brush part"),
        ({"collision": "magic"}, "collision: expected one of"),
        ({"colour": "red"}, r"unknown key\(s\) \['colour'\]"),
    ],
)
def test_spec_errors_name_the_field(tmp_path, over, match):
    with pytest.raises(ConfigError, match=match):
        load_mesh_object(spec=str(_spec(tmp_path, **over)))


def test_missing_spec_file(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_spec(tmp_path / "nope.yaml")


def test_mug_spec(mug):
    assert mug.class_name == "cup" and mug.instance == "pybullet_mug"
    assert set(mug.part_names[i] for i in np.unique(mug.face_parts)) == {
        "body", "rim", "cup_handle",
    }  # fmt: skip
    assert len(mug.collision_hulls) > 4  # hollow: decomposed, not one hull
    # the cavity is free: no hull contains the point in the middle of the cup
    from scipy.spatial import Delaunay

    inside = [Delaunay(h).find_simplex([0, 0, 0.06]) >= 0 for h in mug.collision_hulls]
    assert not any(inside)
    assert (SPEC_DIR / "pybullet_mug.yaml").is_file()
