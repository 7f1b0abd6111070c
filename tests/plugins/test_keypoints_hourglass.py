"""The hourglass keypoint detector: triangulation, peaks, crops, network, model file, detector.

Synthetic data throughout (cameras of the rig, analytic points, tiny untrained networks); the
shipped model runs on one real MuJoCo render in the contract test at the end.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from synthetic import sphere_views

from taskgrasp_core.cameras import CameraRig
from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.types import Keypoints3D, KeypointSchema, SceneLayout
from taskgrasp_plugins.keypoints.hourglass import weights as wfile
from taskgrasp_plugins.keypoints.hourglass.crop import Crop, cut, network_input, object_crop
from taskgrasp_plugins.keypoints.hourglass.datagen import project, visibility_labels
from taskgrasp_plugins.keypoints.hourglass.detector import HourglassDetector, ViewDetection
from taskgrasp_plugins.keypoints.hourglass.network import (
    StackedHourglass,
    gaussian_heatmaps,
    soft_argmax_peaks,
)
from taskgrasp_plugins.keypoints.hourglass.train import augment, targets
from taskgrasp_plugins.keypoints.hourglass.triangulate import (
    dlt,
    projection_matrix,
    reproject,
    triangulate,
)

SCHEMAS = {
    "screwdriver": KeypointSchema(
        "screwdriver", ("handle_start", "handle_end", "tip"), ((0, 1), (1, 2))
    ),
    "brush": KeypointSchema("brush", ("handle_start", "handle_end"), ((0, 1),)),
}


def _cameras():
    return CameraRig().cameras(SceneLayout())


def _projections(point):
    cams = _cameras()
    P = [projection_matrix(c) for c in cams]
    uv, z = reproject(P, point)
    return cams, P, uv, z


# --------------------------------------------------------------------------------------------
# Triangulation
# --------------------------------------------------------------------------------------------


def test_dlt_recovers_a_point_exactly_from_the_rig_cameras():
    X = np.array([0.53, -0.04, 0.05])
    cams, P, uv, z = _projections(X)
    assert np.all(z > 0)
    # The projection agrees with the datagen's projection of the same camera.
    uv2, z2 = project(cams[0], X[None])
    assert np.allclose(uv2[0], uv[0]) and np.isclose(z2[0], z[0])
    assert np.allclose(dlt(P, uv), X, atol=1e-9)
    assert np.allclose(dlt(P[:2], uv[:2]), X, atol=1e-9)


def test_weighted_dlt_ignores_a_zero_weight_view():
    X = np.array([0.47, 0.03, 0.02])
    _, P, uv, _ = _projections(X)
    bad = uv.copy()
    bad[2] += [40.0, -25.0]
    assert np.linalg.norm(dlt(P, bad) - X) > 1e-3  # unweighted: pulled away
    assert np.allclose(dlt(P, bad, np.array([1.0, 1.0, 0.0, 1.0])), X, atol=1e-9)


def test_triangulate_rejects_an_outlier_view_with_full_confidence():
    X = np.array([0.5, 0.0, 0.04])
    _, P, uv, _ = _projections(X)
    uv = uv.copy()
    uv[1] += [60.0, 30.0]
    t = triangulate(P, uv, np.ones(4), gate_px=5.0)
    assert t.point_world is not None
    assert t.inliers == (0, 2, 3)
    assert np.allclose(t.point_world, X, atol=1e-9)
    assert t.confidence == pytest.approx(0.75)


def test_triangulate_reports_missing_below_two_confident_views():
    X = np.array([0.5, 0.0, 0.04])
    _, P, uv, _ = _projections(X)
    t = triangulate(P, uv, np.array([0.9, 0.1, 0.2, 0.05]), min_confidence=0.3)
    assert t.point_world is None and "1 of 4 views" in t.reason


def test_triangulate_reports_disagreeing_views():
    X = np.array([0.5, 0.0, 0.04])
    _, P, uv, _ = _projections(X)
    uv = uv + np.random.default_rng(2).normal(0.0, 40.0, (4, 2))
    # No pair of views agrees within the gate (two rays can, if the error runs along the
    # epipolar line; these offsets do not).
    for a in range(4):
        for b in range(a + 1, 4):
            px, _ = reproject([P[a], P[b]], dlt([P[a], P[b]], uv[[a, b]]))
            assert np.linalg.norm(px - uv[[a, b]], axis=1).max() > 3.0
    t = triangulate(P, uv, np.ones(4), gate_px=3.0)
    assert t.point_world is None and "disagree" in t.reason


# --------------------------------------------------------------------------------------------
# Peaks, targets and augmentation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("xy", [(10.3, 7.6), (20.5, 20.5), (3.9, 28.2)])
def test_soft_argmax_finds_a_gaussian_peak_to_a_fiftieth_of_a_pixel(xy):
    hm = gaussian_heatmaps(torch.tensor([[xy]]), torch.tensor([[0.8]]), 32, 1.0)
    got, conf = soft_argmax_peaks(hm, radius=3)
    assert got.shape == (1, 1, 2) and conf.shape == (1, 1)
    assert np.allclose(got[0, 0].numpy(), xy, atol=0.02)
    # Confidence is the highest pixel: 0.8 at most, a little less off the pixel grid.
    assert 0.6 < float(conf) <= 0.8 + 1e-6


def test_soft_argmax_ignores_a_distant_second_mode():
    hm = gaussian_heatmaps(
        torch.tensor([[[8.2, 9.0], [25.0, 25.0]]]), torch.tensor([[1.0, 0.6]]), 32, 1.0
    ).sum(dim=1, keepdim=True)
    got, _ = soft_argmax_peaks(hm, radius=2)
    assert np.allclose(got[0, 0].numpy(), (8.2, 9.0), atol=0.02)


def test_targets_put_each_class_on_its_own_channels_with_visibility_amplitudes():
    layout = [slice(0, 3), slice(3, 5)]
    # Crop pixel 4 i + 1.5 is the centre of heatmap pixel i (128 -> 32).
    kp = torch.tensor([[[21.5, 29.5], [61.5, 61.5], [0, 0]], [[41.5, 41.5], [300.0, 9.5], [0, 0]]])
    vis = torch.tensor([[2, 1, 0], [2, 2, 0]], dtype=torch.int8)
    cls = torch.tensor([0, 1])
    tgt, wgt = targets(kp, vis, cls, layout, 5, 128, 32, 1.0, 0.5)
    assert tgt.shape == (2, 5, 32, 32)
    assert wgt.tolist() == [[1, 1, 1, 0, 0], [0, 0, 0, 1, 1]]
    assert float(tgt[0, 0, 7, 5]) == pytest.approx(1.0) and float(tgt[0, 1, 15, 15]) == 0.5
    assert float(tgt[0, 2].max()) == 0.0  # not visible: empty map
    assert float(tgt[1, 4].max()) == 0.0  # outside the crop: empty map
    assert float(tgt[1, :3].abs().max()) == 0.0


def test_augment_moves_keypoints_with_the_image():
    s = 64
    gen = torch.Generator().manual_seed(3)
    kp = torch.tensor([[[20.0, 40.0], [45.0, 15.0]]])
    x = torch.zeros(1, 5, s, s)
    for u, v in kp[0].tolist():
        x[0, :3] += gaussian_heatmaps(torch.tensor([[[u, v]]]), torch.ones(1, 1), s, 1.5)[0, 0]
    for _ in range(5):
        y, kp2 = augment(x, kp, gen)
        brightness = y[0, :3].sum(0)
        for u, v in kp2[0].tolist():
            iu, iv = int(round(u)), int(round(v))
            if 2 <= iu < s - 2 and 2 <= iv < s - 2:
                win = brightness[iv - 2 : iv + 3, iu - 2 : iu + 3]
                assert float(win.max()) == pytest.approx(float(brightness.max()), rel=0.6)
                py, px = np.unravel_index(int(win.argmax()), win.shape)
                assert abs(py - 2) <= 1 and abs(px - 2) <= 1


# --------------------------------------------------------------------------------------------
# Crops
# --------------------------------------------------------------------------------------------


def test_crop_maps_are_inverse_and_match_the_resampled_image():
    views, _ = sphere_views(radius_m=0.03)
    v = views[0]
    c = object_crop(v, 64, 0.15)
    uv = np.array([[100.0, 50.0], [c.x0_px + 3.0, c.y0_px + 7.5]])
    assert np.allclose(c.to_image(c.to_crop(uv)), uv)
    assert np.allclose(c.to_crop(uv), uv @ c.A_crop_img[:, :2].T + c.A_crop_img[:, 2])
    rgb, mask, depth = cut(v, c)
    assert rgb.shape == (64, 64, 3) and mask.shape == (64, 64) and depth.dtype == np.float32
    # The mask's centre of mass lands at the crop centre (the box is centred on the mask).
    ys, xs = np.nonzero(mask)
    assert abs(xs.mean() - 31.5) < 3 and abs(ys.mean() - 31.5) < 3
    x = network_input(rgb, mask, depth)
    assert x.shape == (5, 64, 64) and x.dtype == np.float32
    assert abs(float(np.median(x[4][mask > 0]))) < 0.05  # depth relative to the object


def test_empty_mask_error_names_the_view():
    views, _ = sphere_views(radius_m=0.03)
    v = views[2]
    empty = type(v)(v.camera, v.rgb, v.depth_m, np.zeros_like(v.mask), v.depth_var_m2)
    with pytest.raises(InputError, match=v.camera.name):
        object_crop(empty, 64, 0.1)


def test_visibility_labels_compare_projected_and_rendered_depth():
    views, centre = sphere_views(radius_m=0.03)
    v = views[0]
    pts = np.array([centre, centre + [5.0, 0, 0]])  # the centre: 3 cm behind the front surface
    uv, z = project(v.camera, pts)
    assert visibility_labels(v, uv, z, 0.04).tolist() == [2, 0]
    assert visibility_labels(v, uv, z, 0.01).tolist() == [1, 0]


# --------------------------------------------------------------------------------------------
# Network and model file
# --------------------------------------------------------------------------------------------


def test_network_outputs_one_heatmap_stack_per_hourglass():
    net = StackedHourglass(n_channels=16, n_stacks=3, n_features=16, input_px=64, heatmap_px=16)
    out = net(torch.zeros(2, 5, 64, 64))
    assert len(out) == 3 and all(o.shape == (2, 16, 16, 16) for o in out)


def test_network_rejects_resolutions_that_are_not_a_power_of_two_apart():
    with pytest.raises(ConfigError, match="power of two"):
        StackedHourglass(n_channels=4, input_px=96, heatmap_px=32)
    with pytest.raises(ConfigError, match="divisible"):
        StackedHourglass(n_channels=4, input_px=96, heatmap_px=12, depth=3)


NET = dict(n_channels=5, n_stacks=2, n_features=8, input_px=32, heatmap_px=8, depth=2)
KEYPOINTS = {
    "screwdriver": ["handle_start", "handle_end", "tip"],
    "brush": ["handle_start", "handle_end"],
}


def _tiny_model(path, **network):
    torch.manual_seed(0)
    kw = {**NET, **network}
    net = StackedHourglass(**kw)
    wfile.save(
        path,
        state_dict=net.state_dict(),
        classes=list(KEYPOINTS),
        keypoints=KEYPOINTS,
        network=kw,
        crop={"pad_frac": 0.15},
        training={"note": "test"},
    )
    return net


def test_model_file_round_trip_and_channels(tmp_path):
    p = tmp_path / "m.pt"
    net = _tiny_model(p)
    m = wfile.load(p)
    assert m.classes == ("screwdriver", "brush") and m.n_channels == 5
    assert m.channels(SCHEMAS["screwdriver"]) == slice(0, 3)
    assert m.channels(SCHEMAS["brush"]) == slice(3, 5)
    net2 = StackedHourglass(**m.network)
    net2.load_state_dict(m.state_dict)
    x = torch.rand(1, 5, 32, 32)
    net.eval(), net2.eval()
    assert torch.allclose(net(x)[-1], net2(x)[-1])


def test_model_file_class_or_keypoint_mismatch_names_both(tmp_path):
    p = tmp_path / "m.pt"
    _tiny_model(p)
    m = wfile.load(p)
    with pytest.raises(InputError, match=r"\['screwdriver', 'brush'\].*'cup'"):
        m.channels(KeypointSchema("cup", ("top", "bottom", "handle"), ()))
    with pytest.raises(InputError, match=r"'handle_start', 'handle_end'\].*\['start', 'end'\]"):
        m.channels(KeypointSchema("brush", ("start", "end"), ()))


def test_missing_corrupt_or_other_version_model_file_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="nope.pt"):
        wfile.load(tmp_path / "nope.pt")
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"not a torch file at all")
    with pytest.raises(InputError, match="corrupt.pt"):
        wfile.load(bad)
    old = tmp_path / "old.pt"
    torch.save({"format": wfile.FORMAT, "version": 99}, old)
    with pytest.raises(InputError, match=r"old.pt has version 99"):
        wfile.load(old)
    other = tmp_path / "other.pt"
    torch.save({"some": "checkpoint"}, other)
    with pytest.raises(InputError, match="other.pt is not"):
        wfile.load(other)


def test_model_file_whose_tensors_do_not_fit_its_network_is_rejected(tmp_path):
    p = tmp_path / "m.pt"
    net = StackedHourglass(**NET)
    wfile.save(
        p,
        state_dict=net.state_dict(),
        classes=list(KEYPOINTS),
        keypoints=KEYPOINTS,
        network={**NET, "n_features": 16},
        crop={"pad_frac": 0.15},
    )
    with pytest.raises(InputError, match="m.pt"):
        HourglassDetector(weights=str(p))


# --------------------------------------------------------------------------------------------
# Detector (2D detections replaced by exact projections to test the 3D logic)
# --------------------------------------------------------------------------------------------


class _ProjectingDetector(HourglassDetector):
    """Detections are the exact projections of given points with given confidences."""

    points: np.ndarray
    conf: np.ndarray  # (views, K)

    def detect_2d(self, views, schema):
        self.model_file.channels(schema)
        out = []
        for i, v in enumerate(views):
            uv, _ = project(v.camera, self.points)
            out.append(
                ViewDetection(
                    v.camera.name, Crop(0, 0, 1, 1), np.zeros((len(uv), 1, 1)), uv, self.conf[i]
                )
            )
        return tuple(out)


def test_detector_triangulates_reports_missing_and_checks_depth(tmp_path):
    p = tmp_path / "m.pt"
    _tiny_model(p)
    views, centre = sphere_views(radius_m=0.03)
    det = _ProjectingDetector(weights=str(p), depth_check_m=0.04, min_confidence=0.3)
    det.points = np.array([centre, centre + [0.0, 0.0, 0.025], centre + [0.0, 0.0, 0.3]])
    det.conf = np.array([[0.9, 0.1, 0.9], [0.8, 0.2, 0.9], [0.9, 0.9, 0.9], [0.7, 0.1, 0.9]])
    kp = det.detect(views, SCHEMAS["screwdriver"])
    assert isinstance(kp, Keypoints3D)
    assert kp.names == ("handle_start",) and kp.links == ()
    assert np.allclose(kp.position("handle_start"), centre, atol=1e-6)
    assert kp.confidence[0] == pytest.approx((0.9 + 0.8 + 0.9 + 0.7) / 4)
    assert "1 of 4 views" in kp.missing["handle_end"]
    assert "depth points" in kp.missing["tip"]


def test_detector_rejects_bad_settings():
    with pytest.raises(ConfigError, match="keypoints.min_views"):
        HourglassDetector(min_views=1)
    with pytest.raises(ConfigError, match="keypoints.device"):
        HourglassDetector(device="tpu")


def test_detector_runs_the_tiny_network_on_synthetic_views(tmp_path):
    p = tmp_path / "m.pt"
    _tiny_model(p)
    views, _ = sphere_views(radius_m=0.03)
    det = HourglassDetector(weights=str(p))
    d2 = det.detect_2d(views, SCHEMAS["brush"])
    assert len(d2) == 4 and d2[0].heatmaps.shape == (2, 8, 8)
    assert d2[0].uv_px.shape == (2, 2) and np.all((d2[0].confidence >= 0) & (d2[0].confidence <= 1))
    # Peaks lie inside the crop.
    c = d2[0].crop
    assert np.all(d2[0].uv_px >= [c.x0_px - 1, c.y0_px - 1])
    assert np.all(d2[0].uv_px <= [c.x0_px + c.side_px, c.y0_px + c.side_px])
    kp = det.detect(views, SCHEMAS["brush"])
    assert set(kp.names) | set(kp.missing) == {"handle_start", "handle_end"}


def test_registered_under_keypoints_hourglass():
    from taskgrasp_core.plugins import load_registry

    reg, _ = load_registry()
    assert "hourglass" in reg.names("keypoints")


# --------------------------------------------------------------------------------------------
# Contract: the shipped model on one real render
# --------------------------------------------------------------------------------------------


def test_shipped_model_on_a_mujoco_render_of_a_held_out_instance():
    import dataclasses

    from taskgrasp_core.types import SceneSpec
    from taskgrasp_plugins.keypoints.hourglass.datagen import pose_on_tray
    from taskgrasp_plugins.objects.library import make_screwdriver
    from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend

    if not wfile.DEFAULT_WEIGHTS.is_file():
        pytest.fail(f"the packaged model {wfile.DEFAULT_WEIGHTS} is missing")
    layout = SceneLayout()
    obj = make_screwdriver(instance="random", seed=3)
    obj = dataclasses.replace(obj)
    sim = MujocoPandaBackend(settle_time_s=0.3)
    try:
        state = sim.reset(
            SceneSpec(layout, obj, pose_on_tray(obj, layout, np.random.default_rng(3), 0.03)), 3
        )
        views = sim.render(CameraRig().cameras(layout))
        truth = sim.keypoints_world()
    finally:
        sim.close()
    assert state is not None
    kp = HourglassDetector().detect(views, obj.keypoint_schema)
    assert set(kp.names) | set(kp.missing) == set(obj.keypoint_names)
    assert len(kp.names) >= 2, kp.missing
    err_m = [np.linalg.norm(kp.position(n) - truth.position(n)) for n in kp.names]
    # A sanity bound, not the accuracy target (benchmarks/bench_keypoints.py measures that):
    # the shipped model's median on screwdrivers is ~1.2 mm (95th percentile ~3 mm); an
    # untrained or channel-swapped one is off by 6-12 cm, the first short-trained one by 1-2 cm.
    assert len(kp.names) == 3, kp.missing
    assert float(np.median(err_m)) < 0.006, dict(zip(kp.names, err_m, strict=True))
    assert float(np.max(err_m)) < 0.015, dict(zip(kp.names, err_m, strict=True))
    assert np.all((kp.confidence > 0) & (kp.confidence <= 1))
    assert all(kp.names[a] in obj.keypoint_names for a, _ in kp.links)
    assert math.isfinite(float(np.sum(kp.confidence)))


def test_datagen_refuses_evaluation_seeds(tmp_path):
    from taskgrasp_plugins.keypoints.hourglass.datagen import generate

    with pytest.raises(ConfigError, match="seed0"):
        generate(tmp_path, 1, seed0=999)


def _tiny_dataset(d, seeds=(100001, 100002, 100003, 100004), s=32):
    """A datagen directory of random crops: brush and screwdriver rows in turn."""
    rng = np.random.default_rng(0)
    n = len(seeds)
    cls = np.array([i % 2 for i in range(n)], np.int64)
    kp = rng.uniform(4, s - 4, (n, 3, 2)).astype(np.float32)
    vis = np.full((n, 3), 2, np.int8)
    vis[cls == 1, 2] = 0  # brush has two keypoints
    d.mkdir()
    np.savez(
        d / "shard_000.npz",
        rgb=rng.integers(0, 255, (n, s, s, 3), dtype=np.uint8),
        mask=np.ones((n, s, s), np.uint8),
        depth_m=np.full((n, s, s), 0.5, np.float16),
        class_index=cls,
        seed=np.array(seeds, np.int64),
        keypoints_px=kp,
        visibility=vis,
    )
    manifest = {
        "format": "taskgrasp-keypoint-crops/1",
        "classes": list(KEYPOINTS),
        "keypoints": KEYPOINTS,
        "settings": {"seed0": seeds[0], "crop_px": s, "pad_frac": 0.15},
        "shards": [{"file": "shard_000.npz", "scenes": n, "rows": n}],
    }
    (d / "manifest.json").write_text(json.dumps(manifest))
    return d


TRAIN_NET = dict(n_stacks=2, n_features=8, input_px=32, heatmap_px=8, depth=2)


def test_training_resumes_drops_rows_and_starts_from_a_model_file(tmp_path):
    from taskgrasp_plugins.keypoints.hourglass import train as tr

    data = _tiny_dataset(tmp_path / "d")
    kw = dict(TRAIN_NET, batch_size=2, val_every_iters=1000, checkpoint_every=2)
    tr.train([data], tmp_path / "run", iterations=2, **kw)
    first = tr.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert first["iteration"] == 2
    # The same command with more iterations resumes from the checkpoint.
    tr.train([data], tmp_path / "run", iterations=4, **kw)
    assert tr.load_checkpoint(tmp_path / "run" / "checkpoint.pt")["iteration"] == 4
    # --drop leaves the brush rows of that directory out.
    summary, rows = tr.load_data([data], tr.parse_drop([f"{data}=brush"], [data]))
    assert set(rows["class_index"].tolist()) == {0}
    assert summary["sources"][0]["rows_used"] == 2
    with pytest.raises(InputError, match="not one of the --data"):
        tr.parse_drop([f"{tmp_path}/other=brush"], [data])
    with pytest.raises(InputError, match="no class"):
        tr.load_data([data], {data: {"spoon"}})
    # --init starts from the model file's weights; another architecture is refused.
    model = wfile.load(tmp_path / "run" / "hourglass.pt")
    tr.train([data], tmp_path / "ft", iterations=0, init=model.path, **kw)
    tuned = wfile.load(tmp_path / "ft" / "hourglass.pt")
    assert all(torch.equal(tuned.state_dict[k], v) for k, v in model.state_dict.items())
    assert tuned.training["init"]["file"] == model.path.name  # a name, no machine path
    with pytest.raises(InputError, match="--init"):
        tr.train([data], tmp_path / "ft2", iterations=1, init=model.path, **{**kw, "depth": 1})


def test_foreground_weight_counts_the_peak_pixels_more():
    from taskgrasp_plugins.keypoints.hourglass.train import heatmap_loss

    tgt = torch.zeros(1, 2, 8, 8)
    tgt[0, 0, 3, 3] = 1.0
    wgt = torch.tensor([[1.0, 0.0]])
    miss_peak = [torch.zeros_like(tgt)]  # predicts nothing where the keypoint is
    miss_bg = [tgt.clone()]
    miss_bg[0][0, 0, 6, 6] = 1.0  # one spurious pixel elsewhere
    assert heatmap_loss(miss_peak, tgt, wgt, 0.0) == pytest.approx(1 / 64)
    assert heatmap_loss(miss_peak, tgt, wgt, 0.0) == heatmap_loss(miss_bg, tgt, wgt, 0.0)
    assert heatmap_loss(miss_peak, tgt, wgt, 9.0) == pytest.approx(10 / 64)
    assert heatmap_loss(miss_bg, tgt, wgt, 9.0) == pytest.approx(1 / 64)
    # The second channel is not the sample's class: its errors do not count.
    other = [tgt.clone()]
    other[0][0, 1] = 5.0
    assert heatmap_loss(other, tgt, wgt, 9.0) == 0.0


class _Payload:
    """Stands for any pickled object: unpickling it would import and run this module's code."""

    def __reduce__(self) -> tuple:
        return (print, ("code from the checkpoint ran",))


def test_a_checkpoint_holding_a_pickled_object_is_refused(tmp_path, capsys):
    from taskgrasp_plugins.keypoints.hourglass import train as tr

    bad = tmp_path / "checkpoint.pt"
    torch.save({"model": {}, "optimizer": {}, "config": _Payload()}, bad)
    with pytest.raises(InputError, match=r"checkpoint .*checkpoint\.pt: not a checkpoint of"):
        tr.load_checkpoint(bad)
    assert "code from the checkpoint ran" not in capsys.readouterr().out
    # The same refusal when training resumes from it.
    data = _tiny_dataset(tmp_path / "d")
    run = tmp_path / "run"
    run.mkdir()
    bad.replace(run / "checkpoint.pt")
    with pytest.raises(InputError, match="refused"):
        tr.train([data], run, iterations=2, **dict(TRAIN_NET, batch_size=2))
    assert "code from the checkpoint ran" not in capsys.readouterr().out
