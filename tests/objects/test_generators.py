"""Geometry, labels, keypoints, instances and ranges of the generated objects."""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np
import pytest

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects import library
from taskgrasp_plugins.objects.meshing import signed_volume
from taskgrasp_plugins.objects.resting import drop_test
from taskgrasp_plugins.objects.suitability import surface_index

CLASSES = library.CLASSES


def _edges_ok(F: np.ndarray) -> tuple[bool, bool]:
    """(every undirected edge in exactly 2 faces, every directed edge once = consistent)."""
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    und = np.sort(directed, axis=1)
    _, counts = np.unique(und, axis=0, return_counts=True)
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    return bool(np.all(counts == 2)), bool(np.all(dcounts == 1))


def _winding(V: np.ndarray, F: np.ndarray, p: np.ndarray) -> float:
    """Generalised winding number of point p (1 inside, 0 outside)."""
    a, b, c = (V[F[:, i]] - p for i in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", b, c) * la
        + np.einsum("ij,ij->i", c, a) * lb
    )
    return float(np.sum(2 * np.arctan2(num, den)) / (4 * np.pi))


def test_all_objects_watertight_labelled_and_massive(canonical_objects, mug):
    for key, obj in [*canonical_objects.items(), (("cup", "pybullet_mug"), mug)]:
        closed, consistent = _edges_ok(obj.faces)
        assert closed and consistent, key
        assert signed_volume(obj.vertices_obj, obj.faces) > 0, key
        assert len(obj.face_parts) == len(obj.faces)
        assert obj.face_parts.min() >= 0 and obj.face_parts.max() < len(obj.part_names)
        assert abs(obj.vertices_obj[:, 2].min()) < 1e-9, key  # rests on z = 0
        assert np.all(np.linalg.eigvalsh(obj.inertia_obj) > 0), key
        assert len(obj.collision_hulls) == len(obj.hull_friction) >= 1


def test_every_class_part_is_used(canonical_objects):
    for cls_name in CLASSES:
        used = set()
        for (c, _), obj in canonical_objects.items():
            if c == cls_name:
                used |= {obj.part_names[i] for i in np.unique(obj.face_parts)}
        names = canonical_objects[(cls_name, "canonical_0")].part_names
        assert used == set(names), cls_name


def test_keypoints_on_or_inside(canonical_objects, mug):
    for key, obj in [*canonical_objects.items(), (("cup", "pybullet_mug"), mug)]:
        idx = surface_index(obj)
        _, dist = idx.nearest(obj.keypoints_obj)
        for name, p, d in zip(obj.keypoint_names, obj.keypoints_obj, dist, strict=True):
            if obj.class_name == "cup" and name == "top":
                # centre of the opening: on the axis at rim height, not on the material
                assert abs(p[2] - obj.vertices_obj[:, 2].max()) < 2e-3, key
                continue
            inside = _winding(obj.vertices_obj, obj.faces, p) > 0.5
            assert inside or d < 1e-3, (key, name, d)


def test_mass_and_heavy_hammer_head(canonical_objects):
    masses = {k: o.mass_kg for k, o in canonical_objects.items()}
    assert 0.04 < masses[("screwdriver", "canonical_0")] < 0.2
    assert 0.2 < masses[("cup", "canonical_0")] < 0.5
    assert 0.3 < masses[("hammer", "canonical_0")] < 0.9
    for i in range(3):
        h = canonical_objects[("hammer", f"canonical_{i}")]
        butt, top = h.keypoint("handle_start"), h.keypoint("handle_end")
        s = (h.com_obj - butt) @ (top - butt) / np.sum((top - butt) ** 2)
        assert s > 0.6, s  # COM toward the head


@pytest.mark.parametrize("cls_name", CLASSES)
def test_random_instances_deterministic_and_in_range(cls_name):
    mod = importlib.import_module(f"taskgrasp_plugins.objects.{cls_name}")
    factory = library.generated_classes()[cls_name]
    a = factory(instance="random", seed=7)
    b = factory(instance="random", seed=7)
    c = factory(instance="random", seed=8)
    assert a.instance == "random_7"
    np.testing.assert_array_equal(a.vertices_obj, b.vertices_obj)
    assert a.vertices_obj.shape != c.vertices_obj.shape or not np.allclose(
        a.vertices_obj, c.vertices_obj
    )
    params_cls = next(
        v for k, v in vars(mod).items() if dataclasses.is_dataclass(v) and k.endswith("Params")
    )
    from taskgrasp_plugins.objects.params import check_params, sample_params

    for seed in range(20):
        p = sample_params(params_cls, mod.RANGES, mod.CHOICES, cls_name, seed)
        check_params(p, mod.RANGES, mod.CHOICES, cls_name)  # raises if out of range
    for p in mod.CANONICAL.values():
        check_params(p, mod.RANGES, mod.CHOICES, cls_name)


def test_screwdriver_dimensions_follow_the_brief(canonical_objects):
    for i in range(3):
        o = canonical_objects[("screwdriver", f"canonical_{i}")]
        hl = np.linalg.norm(o.keypoint("handle_end") - o.keypoint("handle_start"))
        sl = np.linalg.norm(o.keypoint("tip") - o.keypoint("handle_end"))
        assert 0.090 - 1e-6 <= hl <= 0.120 + 1e-6
        assert 0.075 - 1e-6 <= sl <= 0.150 + 1e-6


def test_scale_and_bad_settings():
    a = library.make_screwdriver()
    b = library.make_screwdriver(scale=2.0)
    np.testing.assert_allclose(b.vertices_obj, 2 * a.vertices_obj)
    assert b.mass_kg == pytest.approx(8 * a.mass_kg)
    with pytest.raises(ConfigError, match="canonical_0"):
        library.make_screwdriver(instance="nope")
    with pytest.raises(ConfigError, match="scale"):
        library.make_hammer(scale=-1.0)
    with pytest.raises(ConfigError, match="seed"):
        library.make_spoon(instance="random", seed="x")


def test_registration_lists_all_names():
    names = set(library.taskgrasp_register_objects())
    assert names == {*CLASSES, "mesh"}


@pytest.mark.parametrize("cls_name", CLASSES)
def test_canonical_objects_come_to_rest(canonical_objects, cls_name):
    for i in range(3):
        r = drop_test(canonical_objects[(cls_name, f"canonical_{i}")])
        assert r.linear_speed_m_s < 1e-3, (cls_name, i, r)
        assert r.penetration_m < 2e-3 and abs(r.lowest_z_m) < 3e-3, (cls_name, i, r)
        assert r.tilt_rad < 0.1, (cls_name, i, r)  # stays as it was placed


def test_random_brushes_rest_on_their_bristles():
    from taskgrasp_plugins.objects import brush
    from taskgrasp_plugins.objects.meshing import MATERIALS  # noqa: F401  (densities used)

    # seeds 0 and 100045 once drew a long plastic handle on a short block
    for seed in (0, 27, 100045):
        o = library.make_brush(instance="random", seed=seed)
        r = drop_test(o)
        assert r.linear_speed_m_s < 1e-3 and r.tilt_rad < 0.1, (seed, r)
    bad = brush.BrushParams(0.175, 0.022, 0.015, 0.004, 0.100, 0.046, 0.012, 0.026, "plastic")
    assert not brush.rests_on_bristles(bad)
    with pytest.raises(ConfigError, match="no stable resting facet"):
        brush.build(bad, "bad")  # the predicate agrees with the resting analysis
    good = dataclasses.replace(bad, handle_material="wood", handle_length_m=0.120)
    assert brush.rests_on_bristles(good)
    brush.build(good, "good")


def test_feasible_redraws_keep_feasible_seeds():
    from taskgrasp_plugins.objects import brush
    from taskgrasp_plugins.objects.params import sample_params

    args = (brush.BrushParams, brush.RANGES, brush.CHOICES, "brush")
    for seed in range(40):
        first = sample_params(*args, seed)
        chosen = sample_params(*args, seed, brush.rests_on_bristles)
        assert brush.rests_on_bristles(chosen)
        if brush.rests_on_bristles(first):
            assert chosen == first  # a feasible first draw is the instance it always was
        else:
            assert chosen != first


def test_spoon_handle_arches_from_the_table_to_the_neck(canonical_objects):
    from taskgrasp_plugins.objects import spoon

    for i in range(3):
        name = f"canonical_{i}"
        p = spoon.CANONICAL[name]
        o = canonical_objects[("spoon", name)]
        V = o.vertices_obj
        axis = o.keypoint("handle_end") - o.keypoint("handle_start")
        axis[2] = 0.0
        axis /= np.linalg.norm(axis)
        s = (V - o.keypoint("handle_start")) @ axis  # distance from the butt along the spoon
        handle = (s >= 0) & (s <= p.handle_length_m)
        # the butt rests on the table, the bowl's underside too
        assert V[handle & (s < 0.01), 2].min() < 1e-3
        assert V[s > p.handle_length_m + 0.01, 2].min() < 1e-3
        # the handle's highest point stands clear of the rim, near the neck
        top = V[handle, 2].max()
        assert top >= p.bowl_depth_m + p.apex_rise_m - 1e-3
        s_top = s[handle][np.argmax(V[handle, 2])]
        assert 0.5 * p.handle_length_m < s_top < p.handle_length_m
        # under the apex there is air: the handle's underside is well above the table
        under = V[handle & (np.abs(s - s_top) < 0.003), 2].min()
        assert under > 0.008, (name, under)
