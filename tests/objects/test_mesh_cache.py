"""The on-disk mesh cache (keys, folder, off) and the bounded V-HACD subprocess."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects import mesh_cache, mesh_io
from taskgrasp_plugins.objects.mesh_spec import load


def _spec(folder: Path, **over) -> Path:
    m = trimesh.creation.box(extents=[0.1, 0.04, 0.02])
    m.export(folder / "box.stl")
    d = {
        "class": "brush",
        "mesh": "box.stl",
        "collision": "hull",
        "keypoints": {"handle_start": [-0.05, 0, 0], "handle_end": [0.0, 0, 0]},
        "parts": {"default": "handle"},
        "mass_kg": 0.1,
    }
    d.update(over)
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_second_load_reads_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    spec = _spec(tmp_path)
    first = load(spec).model
    assert list((tmp_path / "c" / "meshes").glob("mesh-*.npz"))

    def no_read(path):
        raise AssertionError(f"read {path} although it is cached")

    monkeypatch.setattr(mesh_io, "read_mesh", no_read)
    again = load(spec).model
    np.testing.assert_array_equal(first.vertices_obj, again.vertices_obj)
    # a changed file is a new key: read again
    m = trimesh.creation.box(extents=[0.2, 0.04, 0.02])
    m.export(tmp_path / "box.stl")
    with pytest.raises(AssertionError, match="although it is cached"):
        load(spec)


def test_cache_folder_precedence_and_off(tmp_path, monkeypatch):
    monkeypatch.delenv("TASKGRASP_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert mesh_cache.cache_dir() == tmp_path / "xdg" / "taskgrasp" / "meshes"
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "env"))
    assert mesh_cache.cache_dir() == tmp_path / "env" / "meshes"
    assert mesh_cache.cache_dir(str(tmp_path / "spec")) == tmp_path / "spec" / "meshes"
    assert mesh_cache.cache_dir("off") is None
    load(_spec(tmp_path, cache_dir="mine"))  # relative to the spec
    assert list((tmp_path / "mine" / "meshes").glob("*.npz"))
    before = set((tmp_path / "env").rglob("*"))
    load(_spec(tmp_path, cache_dir="off"))
    assert set((tmp_path / "env").rglob("*")) == before


def test_keys_cover_parameters():
    a = mesh_cache.cache_key("vhacd", "abc", mesh_cache.VhacdParams().key())
    b = mesh_cache.cache_key("vhacd", "abc", mesh_cache.VhacdParams(resolution=20000).key())
    c = mesh_cache.cache_key("vhacd", "abc", mesh_cache.VhacdParams(timeout_s=1).key())
    assert a != b and a == c  # the timeout does not change the result
    assert mesh_cache.cache_key("m", np.zeros(3)) != mesh_cache.cache_key("m", np.ones(3))


def test_unwritable_cache_only_costs_speed(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(blocker))
    assert load(_spec(tmp_path)).model.mass_kg == pytest.approx(0.1)


def test_run_bounded_times_out_and_kills():
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="V-HACD step: gave up after 0.5 s"):
        mesh_cache.run_bounded(
            [sys.executable, "-c", "import time; time.sleep(60)"], 0.5, "V-HACD step"
        )
    assert time.perf_counter() - t0 < 10


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in state  # a zombie has ended


@pytest.mark.skipif(sys.platform != "linux", reason="parent-death signal is Linux's")
def test_the_subprocess_dies_with_its_parent(tmp_path):
    pid_file = tmp_path / "child.pid"
    child = f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(60)"
    parent = (
        "import sys; from taskgrasp_plugins.objects.mesh_cache import run_bounded; "
        f"run_bounded([sys.executable, '-c', {child!r}], 120, 'sleeper')"
    )
    proc = subprocess.Popen([sys.executable, "-c", parent])
    for _ in range(200):
        if pid_file.is_file() and pid_file.read_text():
            break
        time.sleep(0.05)
    pid = int(pid_file.read_text())
    assert _alive(pid)
    proc.kill()
    proc.wait()
    for _ in range(100):
        if not _alive(pid):
            break
        time.sleep(0.05)
    assert not _alive(pid)


def test_vhacd_timeout_is_a_config_error(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    spec = _spec(tmp_path, collision="decompose", vhacd={"timeout_s": 0.05})
    with pytest.raises(ConfigError, match=r"V-HACD \(vhacd.timeout_s=0.05; lower"):
        load(spec)


def test_vhacd_parameters_are_checked(tmp_path):
    with pytest.raises(
        ConfigError, match=r"spec\.yaml: vhacd\.resolution: expected an integer in \[10000, "
    ):
        load(_spec(tmp_path, collision="decompose", vhacd={"resolution": 0.5}))
    for key, bad in (("timeout_s", 0), ("timeout_s", float("nan")), ("depth", 100)):
        with pytest.raises(ConfigError, match=rf"spec\.yaml: vhacd\.{key}: expected .* in "):
            load(_spec(tmp_path, collision="decompose", vhacd={key: bad}))
    with pytest.raises(ConfigError, match=r"vhacd: unknown key\(s\) \['alpha'\]"):
        load(_spec(tmp_path, collision="decompose", vhacd={"alpha": 1}))


def test_vhacd_decomposes_and_caches(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    spec = _spec(tmp_path, collision="decompose", vhacd={"resolution": 20000})
    hulls = load(spec).model.collision_hulls
    assert len(hulls) >= 1
    lo = np.min([h.min(0) for h in hulls], axis=0)
    assert np.allclose(lo, [-0.05, -0.02, 0.0], atol=3e-3)

    def no_vhacd(*a, **k):
        raise AssertionError("V-HACD ran although its result is cached")

    monkeypatch.setattr(mesh_cache, "vhacd_hulls", no_vhacd)
    assert len(load(spec).model.collision_hulls) == len(hulls)
