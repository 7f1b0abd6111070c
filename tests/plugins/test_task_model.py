"""Task models (Section III-C): keypoint frames, eq. 6, fitting, scoring, files, P3, provider."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import make_pose, rotation_about, transform_points
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import Keypoints3D, SurfaceCloud
from taskgrasp_plugins.constraints import task_model as tm
from taskgrasp_plugins.constraints.exemplar import (
    EXEMPLAR_PARTS,
    EXEMPLARS_DIR,
    Exemplar,
    exemplar_from_cloud,
    exemplar_from_object,
    load_exemplar,
    part_labels,
    sample_surface,
    save_exemplar,
)
from taskgrasp_plugins.constraints.keypoint_frames import (
    FRAME_EIGEN,
    FRAME_KEYPOINTS,
    link_frame,
    nearest_link,
)
from taskgrasp_plugins.grippers.panda_spec import panda_grasp
from taskgrasp_plugins.objects.library import make_cup, make_screwdriver


def _skeleton(obj, T=None, scale=1.0) -> Keypoints3D:
    T = np.eye(4) if T is None else T
    return Keypoints3D(
        obj.keypoint_names,
        transform_points(T, scale * obj.keypoints_obj),
        obj.keypoint_links,
        np.ones(len(obj.keypoint_names)),
    )


def _cloud(points: np.ndarray) -> SurfaceCloud:
    n = len(points)
    return SurfaceCloud(points, np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros(n), np.zeros(n))


@pytest.fixture(scope="module")
def screwdriver_model():
    ex = exemplar_from_object(make_screwdriver(), "tool_use")
    return ex, tm.fit_task_model(ex)


@pytest.fixture(scope="module")
def cup_model():
    ex = exemplar_from_object(make_cup(), "pour")
    return ex, tm.fit_task_model(ex)


# --- keypoint frames and eq. 6 --------------------------------------------------------------


def test_frame_from_a_third_keypoint_puts_it_at_positive_y():
    names = ("a", "b", "c")
    pos = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 0.5], [0.3, 0.2, 0.3]])
    frame, note = link_frame(names, pos, 0, 1, FRAME_KEYPOINTS, pos)
    assert note is None and frame.kind == FRAME_KEYPOINTS and frame.third == "c"
    assert frame.S_m == pytest.approx(0.2)
    assert np.allclose(frame.R.T @ frame.R, np.eye(3), atol=1e-12)
    assert np.allclose(frame.R[:, 0], [0, 0, 1])  # x along the link
    assert (pos[2] - pos[0]) @ frame.R[:, 1] > 0  # the third keypoint at +y
    assert abs((pos[2] - pos[0]) @ frame.R[:, 2]) < 1e-12  # ... in the x-y plane


def test_spherical_coordinates_by_hand():
    """eq. 6: theta = atan2(y, x), phi = arccos(z / S) on the sphere of radius S."""
    names = ("a", "b", "c")
    pos = np.array([[0.0, 0, 0], [0.5, 0, 0], [0.0, 1, 0]])  # x, y, z are the world axes
    frame, _ = link_frame(names, pos, 0, 1, FRAME_KEYPOINTS, pos)
    pts = np.array([[2.0, 0, 0], [0, 3, 0], [0, 0, 1], [-1, -1, 0], [1, 0, 1]])
    theta, phi = frame.spherical(pts)
    assert np.allclose(theta, [0, math.pi / 2, 0, -3 * math.pi / 4, 0])
    assert np.allclose(phi, [math.pi / 2, math.pi / 2, 0, math.pi / 2, math.pi / 4])


def test_collinear_keypoints_fall_back_to_cloud_eigenvectors_with_the_sign_rule():
    obj = make_screwdriver()  # handle_start, handle_end and tip are collinear
    kp = _skeleton(obj)
    pts, _ = sample_surface(obj, 0.003, np.random.default_rng(0))
    frame, note = link_frame(kp.names, kp.positions_world, 0, 1, FRAME_KEYPOINTS, pts)
    assert frame.kind == FRAME_EIGEN and "eigenvectors" in note
    assert np.allclose(frame.R.T @ frame.R, np.eye(3), atol=1e-9)
    y = frame.R[:, 1]
    q = (pts - pts.mean(0)) @ y
    assert np.mean(q**3) >= 0  # the documented sign rule
    with pytest.raises(InputError, match="coincident"):
        link_frame(kp.names, np.zeros((3, 3)), 0, 1, FRAME_KEYPOINTS, pts)


def test_nearest_link_uses_segment_distance():
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])
    pts = np.array([[0.5, 0.1, 0], [1.1, 0.6, 0], [-0.5, 0.0, 0]])
    assert nearest_link(pts, pos, [(0, 1), (1, 2)]).tolist() == [0, 1, 0]


# --- mixtures ---------------------------------------------------------------------------------


def test_theta_wraparound_a_cluster_straddling_pi_is_one_mode():
    """Good points behind the reference (theta near +-pi) straddle atan2's seam."""
    rng = np.random.default_rng(1)
    theta = np.angle(np.exp(1j * (math.pi + rng.normal(0, 0.1, 400))))
    assert theta.min() < -3.0 and theta.max() > 3.0  # really on both sides of the seam
    phi = math.pi / 2 + rng.normal(0, 0.1, 400)
    mix = tm.fit_mixture(
        theta, phi, symmetric=False, max_components=6, concentration=0.1, min_std_rad=0.02, seed=0
    )
    assert abs(mix.theta_cut - math.pi) > 2.5  # the seam was moved away from the cluster
    ld = mix.log_density(np.array([math.pi - 0.05, -math.pi + 0.05, 0.0]), np.full(3, math.pi / 2))
    assert ld[0] == pytest.approx(ld[1], abs=0.5)  # both sides of the seam score alike
    assert ld[0] > ld[2] + 20  # and far above the opposite direction
    assert tm.largest_gap_cut(np.array([3.0, -3.0, 3.1])) == pytest.approx(0.0, abs=0.1)


def test_symmetric_mixture_does_not_depend_on_the_eigenvector_signs():
    rng = np.random.default_rng(2)
    theta, phi = rng.normal(0.8, 0.2, 300), rng.normal(1.0, 0.2, 300)
    mix = tm.fit_mixture(
        theta, phi, symmetric=True, max_components=4, concentration=0.1, min_std_rad=0.05, seed=0
    )
    t, p = rng.uniform(-3, 3, 50), rng.uniform(0, 3, 50)
    base = mix.log_density(t, p)
    assert np.allclose(base, mix.log_density(-t, p))  # y -> -y
    assert np.allclose(base, mix.log_density(t, math.pi - p))  # z -> -z


# --- fitting and scoring ---------------------------------------------------------------------


def test_scores_lie_in_unit_range_and_favour_the_exemplar_parts(screwdriver_model):
    _, model = screwdriver_model
    obj = make_screwdriver(instance="canonical_2")  # shorter handle, longer shaft
    pts, _ = sample_surface(obj, 0.002, np.random.default_rng(3))
    ts = tm.score_points(model, pts, _skeleton(obj))
    assert ts.values.max() == pytest.approx(1.0)  # normalised per object
    assert ts.values.min() >= 0.0
    parts = np.array(part_labels(obj, pts))
    p = ts.values / ts.values.sum()
    assert p[parts == "handle"].sum() > 0.95
    assert ts.frames["handle_start->handle_end"] == FRAME_EIGEN


def test_scores_are_invariant_to_rigid_transforms_and_scale(cup_model):
    """H3: the model reads directions in keypoint frames, so pose and size do not matter."""
    _, model = cup_model
    obj = make_cup(instance="canonical_1")
    pts, _ = sample_surface(obj, 0.003, np.random.default_rng(4))
    base = tm.score_points(model, pts, _skeleton(obj)).values
    rng = np.random.default_rng(5)
    for _ in range(3):
        axis = rng.normal(size=3)
        T = make_pose(rotation_about(axis / np.linalg.norm(axis), rng.uniform(-3, 3)))
        T[:3, 3] = rng.uniform(-1, 1, 3)
        s = rng.uniform(0.7, 1.4)
        moved = transform_points(T, s * pts)
        values = tm.score_points(model, moved, _skeleton(obj, T, s)).values
        assert np.corrcoef(base, values)[0, 1] >= 0.99


def test_missing_keypoint_falls_back_and_is_recorded(cup_model):
    _, model = cup_model
    obj = make_cup()
    pts, _ = sample_surface(obj, 0.004, np.random.default_rng(6))
    full = _skeleton(obj)
    keep = [0, 1]  # top, bottom: the handle keypoint was not detected
    kp = Keypoints3D(
        tuple(full.names[i] for i in keep),
        full.positions_world[keep],
        ((0, 1),),
        np.ones(2),
        {"handle": "seen in fewer than two views"},
    )
    ts = tm.score_points(model, pts, kp)
    assert len(ts.values) == len(pts)
    assert any("handle missing" in n for n in ts.notes)
    assert any("skipped" in n for n in ts.notes)
    # Nothing left to score by: uniform scores, said so.
    lone = Keypoints3D(("top",), full.positions_world[:1], (), np.ones(1))
    ts = tm.score_points(model, pts, lone)
    assert np.all(ts.values == 1.0) and any("no usable link" in n for n in ts.notes)


def test_background_weights_the_density_by_a_posterior(cup_model):
    """log score = min(0, log p_good - log p_support) + log P(good | direction) <= 0."""
    _, model = cup_model
    km = next(m for m in model.mixtures if m.background is not None)
    rng = np.random.default_rng(7)
    t, p = rng.uniform(-3, 3, 200), rng.uniform(0, 3, 200)
    lg = km.mixture.log_density(t, p)
    lb = km.background.log_density(t, p)
    support = np.minimum(0.0, lg - km.support_log_density)
    post = km.log_score(t, p) - support
    assert np.all(post <= 1e-12)
    pi = km.prior_good
    expected = np.log(pi * np.exp(lg) / (pi * np.exp(lg) + (1 - pi) * np.exp(lb)))
    ok = np.isfinite(expected)
    assert ok.sum() > 50 and np.allclose(post[ok], expected[ok], atol=1e-6)


# --- files ----------------------------------------------------------------------------------


def test_model_file_round_trip_and_errors(tmp_path, screwdriver_model):
    _, model = screwdriver_model
    path = tm.save_model(model, tmp_path / "m.json")
    again = tm.load_model(path)
    obj = make_screwdriver()
    pts, _ = sample_surface(obj, 0.004, np.random.default_rng(8))
    a = tm.score_points(model, pts, _skeleton(obj)).values
    assert np.allclose(a, tm.score_points(again, pts, _skeleton(obj)).values)
    doc = json.loads(path.read_text())
    assert doc["format"] == "taskgrasp-task-model" and doc["version"] == tm.MODEL_VERSION
    assert doc["exemplar"]["sha256"] and doc["software"].startswith("taskgrasp")
    text = path.read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 2])
    with pytest.raises(ConfigError, match=r"cut\.json.*corrupt or truncated"):
        tm.load_model(tmp_path / "cut.json")
    (tmp_path / "v9.json").write_text(json.dumps({**doc, "version": 9}))
    with pytest.raises(ConfigError, match=r"v9\.json.*version 9"):
        tm.load_model(tmp_path / "v9.json")
    bad = {**doc, "mixtures": [{**doc["mixtures"][0], "covariances": [[[1, 0], [0, -1]]]}]}
    (tmp_path / "neg.json").write_text(json.dumps(bad))
    with pytest.raises(ConfigError, match=r"neg\.json: mixtures\[0\]"):
        tm.load_model(tmp_path / "neg.json")
    with pytest.raises(ConfigError, match="does not exist"):
        tm.load_model(tmp_path / "nope.json")


def test_exemplar_files_round_trip(tmp_path):
    ex = exemplar_from_object(make_screwdriver(), "handover", spacing_m=0.004)
    path = save_exemplar(ex, tmp_path / "sd.yaml")
    back = load_exemplar(path)
    assert back.sha256() == ex.sha256() and back.parts == ("shaft",)
    assert set(np.array(part_labels(make_screwdriver(), ex.points[ex.good]))) == {"shaft"}
    (tmp_path / "bad.yaml").write_text("format: taskgrasp-exemplar\nversion: 1\nclass: x\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: missing field 'task'"):
        load_exemplar(tmp_path / "bad.yaml")


def test_exemplar_from_a_recorded_cloud_and_a_list_of_good_points():
    rng = np.random.default_rng(9)
    pts = rng.uniform(0, 0.1, (200, 3))
    ex = exemplar_from_cloud(
        pts, [1, 2, 3], {"a": [0, 0, 0], "b": [0.1, 0, 0]}, [("a", "b")], "thing", "use"
    )
    assert ex.good.sum() == 3 and ex.links == ((0, 1),)
    with pytest.raises(InputError, match="good point indices"):
        exemplar_from_cloud(pts, [500], {"a": [0, 0, 0]}, [], "thing", "use")


def test_every_shipped_pair_has_a_model_fitted_on_its_shipped_exemplar():
    shipped = tm.shipped_models()
    for cls, tasks in EXEMPLAR_PARTS.items():
        for task in tasks:
            model = tm.load_model(shipped[f"{cls}/{task}"])
            ex: Exemplar = load_exemplar(EXEMPLARS_DIR / f"{cls}__{task}.yaml")
            assert model.exemplar["sha256"] == ex.sha256()
            assert model.keypoint_names == ex.keypoint_names


# --- provider and P3 ------------------------------------------------------------------------


def test_provider_resolves_models_and_fails_naming_what_is_wrong():
    from taskgrasp_plugins.constraints.task_model import taskgrasp_register_task_models

    provider = taskgrasp_register_task_models()["spherical_gmm"]()
    assert provider.resolve("cup", "tool_use").name == "cup/pour"  # a cup's tool use pours
    assert provider.resolve("screwdriver", "handover").name == "screwdriver/handover"
    with pytest.raises(ConfigError, match=r"no task model 'cup/cut'; available: \["):
        provider.resolve("cup", "cut")
    mapped = type(provider)(model_map={"brush/tool_use": "screwdriver/tool_use"})
    assert mapped.resolve("brush", "tool_use").name == "screwdriver/tool_use"
    other = type(provider)(model="cup/pour")
    sd = make_screwdriver()
    with pytest.raises(ConfigError, match=r"cup/pour.*\['top', 'bottom', 'handle'\].*handle_start"):
        other.point_scores(_cloud(sd.vertices_obj), _skeleton(sd), "screwdriver", "handover")
    with pytest.raises(ConfigError, match="model_map"):
        type(provider)(model_map={"brush": "x"})


def test_screwdriver_tool_use_model_transfers_to_a_brush(tmp_path, screwdriver_model):
    """H2: keypoints matched by name (handle_start, handle_end)."""
    from taskgrasp_plugins.objects.library import make_brush

    _, model = screwdriver_model  # fitted on a mesh sample, like the brush's cloud here
    provider = tm.SphericalGmmTaskModels(model=str(tm.save_model(model, tmp_path / "sd.json")))
    brush = make_brush()
    pts, _ = sample_surface(brush, 0.003, np.random.default_rng(10))
    ts = provider.point_scores(_cloud(pts), _skeleton(brush), "brush", "tool_use")
    assert ts.model == "screwdriver/tool_use"
    parts = np.array(part_labels(brush, pts))
    assert (ts.values / ts.values.sum())[parts == "handle"].sum() > 0.9


def test_p3_is_the_geometric_mean_of_the_contacts_task_scores():
    from taskgrasp_plugins.constraints.task_model import taskgrasp_register_criteria

    crit = taskgrasp_register_criteria()["task"]()
    assert crit.paper_symbol == "P3"
    pts = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]])
    from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec as panda_spec

    ctx = ScoringContext(
        _cloud(pts), panda_spec(), 0.0, "handover", "x", None, np.array([0.81, 0.25, 0.0])
    )
    g = panda_grasp(
        np.eye(4), 0.02, pts[:2] + 0.001, np.zeros((2, 3)) + [0, 0, 1], np.zeros((2, 3))
    )
    assert crit(g, ctx) == pytest.approx(math.sqrt(0.81 * 0.25))  # eq. 5 over k = 2 contacts
    g3 = panda_grasp(np.eye(4), 0.02, pts, np.zeros((3, 3)) + [0, 0, 1], np.zeros((3, 3)))
    assert crit(g3, ctx) == 0.0  # one contact on a forbidden point
    no_model = ScoringContext(_cloud(pts), panda_spec(), 0.0, "handover", "x")
    assert crit(g, no_model) is None


# --- commands -------------------------------------------------------------------------------


def test_exemplar_and_fit_commands_from_a_recorded_cloud(tmp_path, capsys):
    """A user's own class: a PLY cloud, a list of good point indices and a skeleton."""
    import open3d as o3d
    import yaml

    from taskgrasp_plugins.constraints.fit_cli import exemplar_main, fit_main

    obj = make_screwdriver(instance="canonical_1")
    pts, _ = sample_surface(obj, 0.003, np.random.default_rng(11))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.io.write_point_cloud(str(tmp_path / "scan.ply"), pcd)
    good = np.flatnonzero(np.array(part_labels(obj, pts)) == "handle")
    np.savetxt(tmp_path / "good.txt", good, fmt="%d")
    skel = {
        "keypoints": {n: obj.keypoint(n).tolist() for n in obj.keypoint_names},
        "links": [["handle_start", "handle_end"], ["handle_end", "tip"]],
    }
    (tmp_path / "skel.yaml").write_text(yaml.safe_dump(skel))
    args = ["--cloud", str(tmp_path / "scan.ply"), "--good", str(tmp_path / "good.txt")]
    args += ["--keypoints", str(tmp_path / "skel.yaml"), "--class", "driver", "--task", "use"]
    assert exemplar_main([*args, "-o", str(tmp_path / "driver__use.yaml")]) == 0
    assert fit_main([str(tmp_path / "driver__use.yaml"), "-o", str(tmp_path / "models")]) == 0
    out = capsys.readouterr().out
    assert "handle_start (link to handle_end)" in out  # a progress line per keypoint mixture
    model = tm.load_model(tmp_path / "models" / "driver__use.json")
    assert model.name == "driver/use" and len(model.mixtures) == 2
    provider = tm.SphericalGmmTaskModels(models_dir=str(tmp_path / "models"))
    ts = provider.point_scores(_cloud(pts), _skeleton(obj), "driver", "use")
    assert (ts.values / ts.values.sum())[good].sum() > 0.95
    assert exemplar_main(["--cloud", str(tmp_path / "scan.ply"), "-o", "x.yaml"]) == 2
    assert "--cloud needs --good, --keypoints, --class, --task" in capsys.readouterr().err
    assert fit_main([str(tmp_path / "missing.yaml")]) == 2
