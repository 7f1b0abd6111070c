"""Mass distribution of external meshes: per-part density or mass, explicit COM, inertia."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects.mesh_spec import load

L_HANDLE, L_HEAD, W = 0.20, 0.05, 0.02  # a bar: 200 mm handle, 50 mm head, 20 mm square


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "cache"))


def _spec(folder: Path, **over) -> Path:
    m = trimesh.creation.box(extents=[L_HANDLE + L_HEAD, W, W]).subdivide_to_size(0.004)
    m.apply_translation([(L_HANDLE + L_HEAD) / 2, 0, W / 2])
    m.export(folder / "bar.stl")
    d = {
        "class": "hammer",
        "mesh": "bar.stl",
        "collision": "hull",
        "keypoints": {"handle_start": [0, 0, 0.01], "handle_end": [0.2, 0, 0.01],
                      "face": [0.25, 0, 0.01]},
        "parts": {"default": "handle", "regions": [
            {"part": "head", "slab": {"origin": [0, 0, 0], "direction": [1, 0, 0],
                                      "intervals": [[L_HANDLE, 1.0]]}}]},
    }  # fmt: skip
    d.update(over)
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump({k: v for k, v in d.items() if v is not None}))
    return p


def _two_box_truth(rho_handle: float, rho_head: float) -> tuple[float, float]:
    m1 = rho_handle * L_HANDLE * W * W
    m2 = rho_head * L_HEAD * W * W
    return m1 + m2, (m1 * L_HANDLE / 2 + m2 * (L_HANDLE + L_HEAD / 2)) / (m1 + m2)


def test_per_part_density_moves_the_com_toward_the_head(tmp_path):
    loaded = load(_spec(tmp_path, part_density_kg_m3={"handle": 700, "head": 7850}))
    mass, com_x = _two_box_truth(700, 7850)
    m = loaded.model
    assert m.mass_kg == pytest.approx(mass, rel=0.02)
    assert m.com_obj[0] == pytest.approx(com_x, abs=0.002)
    assert np.allclose(m.com_obj[1:], [0, W / 2], atol=5e-4)
    assert loaded.part_mass_kg["head"] == pytest.approx(7850 * L_HEAD * W * W, rel=0.03)
    # uniform density of the same mass: the COM stays mid-bar
    u = load(_spec(tmp_path, mass_kg=mass)).model
    assert u.com_obj[0] == pytest.approx((L_HANDLE + L_HEAD) / 2, abs=1e-9)
    assert m.com_obj[0] - u.com_obj[0] > 0.05


def test_inertia_follows_the_densities(tmp_path):
    m = load(_spec(tmp_path, part_density_kg_m3={"handle": 700, "head": 7850})).model
    # about the COM, around z: two boxes by the parallel-axis theorem
    _, cx = _two_box_truth(700, 7850)
    izz = 0.0
    for rho, x0, length in ((700, 0.0, L_HANDLE), (7850, L_HANDLE, L_HEAD)):
        mi = rho * length * W * W
        izz += mi * (length**2 + W**2) / 12 + mi * (x0 + length / 2 - cx) ** 2
    assert m.inertia_obj[2, 2] == pytest.approx(izz, rel=0.03)
    assert np.allclose(m.inertia_obj, m.inertia_obj.T)
    assert np.all(np.linalg.eigvalsh(m.inertia_obj) > 0)


def test_part_mass_and_the_remainder(tmp_path):
    loaded = load(_spec(tmp_path, mass_kg=0.5, part_mass_kg={"head": 0.4}))
    assert loaded.model.mass_kg == pytest.approx(0.5, rel=1e-6)
    assert loaded.part_mass_kg["head"] == pytest.approx(0.4, rel=1e-6)
    assert loaded.part_mass_kg["handle"] == pytest.approx(0.1, rel=1e-6)
    _, com_x = _two_box_truth(0.1 / (L_HANDLE * W * W), 0.4 / (L_HEAD * W * W))
    assert loaded.model.com_obj[0] == pytest.approx(com_x, abs=0.002)


def test_explicit_com_and_the_parallel_axis_inertia(tmp_path):
    u = load(_spec(tmp_path, mass_kg=0.5)).model
    c = load(_spec(tmp_path, mass_kg=0.5, com=[0.2, 0.0, 0.01])).model
    assert np.allclose(c.com_obj, [0.2, 0.0, 0.01])
    d = 0.2 - u.com_obj[0]
    assert c.inertia_obj[2, 2] == pytest.approx(u.inertia_obj[2, 2] + 0.5 * d * d, rel=1e-9)
    assert c.inertia_obj[0, 0] == pytest.approx(u.inertia_obj[0, 0], rel=1e-9)


def test_user_scale_scales_the_mass_by_its_cube(tmp_path):
    spec = _spec(tmp_path, part_density_kg_m3={"handle": 700, "head": 7850})
    a, b = load(spec).model, load(spec, scale=2.0).model
    assert b.mass_kg == pytest.approx(8 * a.mass_kg, rel=1e-9)
    assert b.inertia_obj[2, 2] == pytest.approx(32 * a.inertia_obj[2, 2], rel=1e-9)


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({}, "no mass given"),
        ({"mass_kg": 1, "density_kg_m3": 700}, "give one"),
        ({"part_density_kg_m3": {"head": 7850}}, r"part\(s\) \['handle'\] have no density"),
        ({"part_density_kg_m3": {"blade": 1}}, "part_density_kg_m3.blade: not a part"),
        ({"part_density_kg_m3": {"head": 1}, "part_mass_kg": {"head": 1}}, "both set"),
        ({"mass_kg": 0.1, "part_mass_kg": {"head": 0.4}}, "less than"),
        ({"part_mass_kg": {"claw": 0.1}, "density_kg_m3": 700}, "claw: the part has no volume"),
        ({"mass_kg": 0.1, "com": [0, 0]}, "com: expected a list of 3"),
    ],
)
def test_mass_errors_name_the_key(tmp_path, over, match):
    with pytest.raises(ConfigError, match=match):
        load(_spec(tmp_path, **over))


def test_hammer_scan_matches_the_generated_hammer():
    """The shipped scan (per-part densities) puts the COM where the generator's is."""
    from taskgrasp_plugins.objects import library
    from taskgrasp_plugins.objects.library import SPEC_DIR

    gen = library.make_hammer(instance="canonical_0")
    scan = load(SPEC_DIR / "hammer_scan.yaml")
    R = scan.T_obj_mesh[:3, :3] / np.linalg.norm(scan.T_obj_mesh[:3, 0])
    yaw = np.radians(35.0)
    R_scan = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    assert np.allclose(R, np.eye(3))  # no pose_offset: the scan keeps its frame
    com_expected = R_scan @ gen.com_obj + [0.12, -0.04, 0.0]
    assert np.linalg.norm(scan.model.com_obj - com_expected) < 0.004
    assert scan.model.mass_kg == pytest.approx(gen.mass_kg, rel=0.03)
