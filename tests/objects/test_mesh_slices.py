"""collision: slices: exact cuts along the principal axis, split into connected pieces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
import yaml
from scipy.spatial import ConvexHull

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects.mesh_spec import load
from taskgrasp_plugins.objects.slices import slice_hulls


def _fork() -> trimesh.Trimesh:
    """A 200 mm bar ending in two 60 mm prongs 30 mm apart (a U seen from above)."""
    bar = trimesh.creation.box(extents=[0.14, 0.05, 0.02])
    bar.apply_translation([0.07, 0, 0])
    prongs = []
    for y in (-0.02, 0.02):
        p = trimesh.creation.box(extents=[0.06, 0.01, 0.02])
        p.apply_translation([0.17, y, 0])
        prongs.append(p)
    import manifold3d as m3d

    def man(m):
        return m3d.Manifold(m3d.Mesh64(vert_properties=np.asarray(m.vertices),
                                       tri_verts=np.asarray(m.faces, dtype=np.uint32)))  # fmt: skip

    u = man(bar) + man(prongs[0]) + man(prongs[1])
    mesh = u.to_mesh64()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def test_slices_cover_the_solid_tightly_and_keep_prongs_apart():
    fork = _fork()
    hulls = slice_hulls(np.asarray(fork.vertices), np.asarray(fork.faces), 10, "fork")
    vol = sum(ConvexHull(h).volume for h in hulls)
    assert vol == pytest.approx(fork.volume, rel=1e-6)  # boxes: the cut pieces are convex
    # the last 3 slabs (x > 0.14) hold two prongs each: two pieces, not one hull across the gap
    far = [h for h in hulls if h[:, 0].min() > 0.14 - 1e-9]
    assert len(far) == 6
    assert all(np.ptp(h[:, 1]) <= 0.01 + 1e-9 for h in far)
    # one convex hull of everything would fill the gap between the prongs
    assert ConvexHull(np.asarray(fork.vertices)).volume > 1.05 * fork.volume


def test_slices_through_a_spec(tmp_path, monkeypatch):
    monkeypatch.setenv("TASKGRASP_CACHE_DIR", str(tmp_path / "c"))
    _fork().export(tmp_path / "fork.stl")
    d = {
        "class": "brush",
        "mesh": "fork.stl",
        "collision": "slices",
        "slices": 4,
        "keypoints": {"handle_start": [0, 0, 0], "handle_end": [0.1, 0, 0]},
        "parts": {"default": "handle"},
        "mass_kg": 0.2,
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    hulls = load(tmp_path / "s.yaml").model.collision_hulls
    assert len(hulls) == 5  # 3 bar slabs + the prong slab in two
    d["slices"] = 0
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match=r"slices: expected an integer in \[1, 200\]"):
        load(tmp_path / "s.yaml")
