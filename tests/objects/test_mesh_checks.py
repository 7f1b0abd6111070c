"""External meshes are checked before any decomposition: size, volume, keypoints near the
surface; malformed files and V-HACD settings fail naming the spec or mesh file."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects import mesh_cache
from taskgrasp_plugins.objects.mesh_spec import load

KEYPOINTS = {"handle_start": [0.0, 0.02, 0.005], "handle_end": [0.07, 0.02, 0.005]}


def _box_obj(x: float = 0.1, y: float = 0.05, z: float = 0.02) -> str:
    return "\n".join(
        [f"v {a} {b} {c}" for a in (0, x) for b in (0, y) for c in (0, z)]
        + ["f 1 2 4 3", "f 5 7 8 6", "f 1 5 6 2", "f 3 4 8 7", "f 1 3 7 5", "f 2 6 8 4"]
    )


def _spec(folder: Path, mesh_text: str | None = None, data: bytes | None = None, **over) -> Path:
    if data is not None:
        (folder / "m.obj").write_bytes(data)
    else:
        (folder / "m.obj").write_text(_box_obj() if mesh_text is None else mesh_text)
    d = {
        "class": "brush",
        "mesh": "m.obj",
        "collision": "hull",
        "keypoints": KEYPOINTS,
        "parts": {"default": "handle"},
        "mass_kg": 0.1,
        "cache_dir": "off",
    }
    d.update(over)
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.fixture
def no_vhacd(monkeypatch):
    """Fail if V-HACD is started: the checks must come before any decomposition."""

    def started(*args, **kwargs):
        raise AssertionError("V-HACD ran before the mesh was checked")

    monkeypatch.setattr(mesh_cache, "vhacd_hulls", started)


def test_the_box_loads(tmp_path, no_vhacd):
    assert load(_spec(tmp_path)).model.class_name == "brush"


@pytest.mark.parametrize("collision", ["hull", "decompose"])
def test_keypoint_1000_m_away_fails_before_decomposition(tmp_path, no_vhacd, collision):
    kps = {**KEYPOINTS, "handle_start": [1000.0, 0.0, 0.0]}
    with pytest.raises(
        ConfigError,
        match=r"spec\.yaml: keypoints\.handle_start: 999\.9 m outside the surface of mesh "
        r"m\.obj, more than the object's size \(0\.114 m across\)",
    ):
        load(_spec(tmp_path, keypoints=kps, collision=collision))


def test_keypoint_a_little_outside_stays_a_warning(tmp_path):
    kps = {**KEYPOINTS, "handle_end": [0.07, 0.02, 0.03]}  # 10 mm above the top face
    loaded = load(_spec(tmp_path, keypoints=kps))
    assert any("keypoints.handle_end: 10.0 mm outside" in w for w in loaded.warnings)


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"units": "m", "scale": 1000}, r"m\.obj: 100 m across .* check units"),
        ({"units": "mm"}, r"m\.obj: 0\.0001 m across .*expected 0\.005 to 1 m"),
    ],
)
def test_wrong_size_fails_naming_the_file_and_the_units(tmp_path, no_vhacd, over, match):
    with pytest.raises(ConfigError, match=match):
        load(_spec(tmp_path, collision="decompose", **over))


@pytest.mark.parametrize("collision", ["hull", "decompose", "slices"])
def test_zero_thickness_sheet_is_a_clear_error(tmp_path, no_vhacd, collision):
    """A zero-volume mesh with ``collision: hull`` once raised ZeroDivisionError."""
    kps = {"handle_start": [0.0, 0.02, 0.0], "handle_end": [0.07, 0.02, 0.0]}
    sliver = _box_obj(z=2e-6)
    with pytest.raises(ConfigError, match=r"m\.obj: encloses 1e-08 m\^3, less than 1e-05"):
        load(_spec(tmp_path, sliver, keypoints=kps, collision=collision))
    flat = "\n".join(
        [f"v {x} {y} 0" for x in (0, 0.1) for y in (0, 0.05)]
        + ["f 1 2 4", "f 1 4 3", "f 1 3 2", "f 2 3 4"]
    )
    with pytest.raises(ConfigError, match=r"m\.obj: encloses no volume"):
        load(_spec(tmp_path, flat, keypoints=kps, collision=collision))


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (bytes(range(256)) * 20, r"mesh file .*m\.obj: holds no triangles"),
        (b"v 0 0 0\nv 1 0\nf 1 2 3\nf 1 9 12\n", r"mesh file .*m\.obj: cannot be read as OBJ"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"mesh file .*m\.obj: cannot be read as OBJ"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 \u00e9\n".encode("latin-1"), r"mesh file .*m\.obj"),
    ],
)
def test_binary_and_malformed_obj_name_the_file(tmp_path, data, match):
    with pytest.raises(ConfigError, match=match):
        load(_spec(tmp_path, data=data))


def test_vhacd_settings_have_ranges_naming_the_spec(tmp_path, no_vhacd):
    with pytest.raises(
        ConfigError, match=r"spec\.yaml: vhacd\.timeout_s: expected a finite number in \(0, 3600\]"
    ):
        load(_spec(tmp_path, collision="decompose", vhacd={"timeout_s": -1}))
