"""Planning from a recorded capture: no simulator imported, the outputs a robot program needs,
the round trip of a simulated trial's capture, segmentation, and bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from taskgrasp_core.capture import CAPTURE_FILE, load_capture
from taskgrasp_core.cli import EXIT_CONFIG_ERROR, run_config
from taskgrasp_core.config import unpack
from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.segmentation import SegmentationSettings, segment_views

SHIPPED = Path(str(resources.files("taskgrasp_core") / "data" / "capture_screwdriver"))
REPO = Path(__file__).resolve().parents[1]

_NO_SIM_SCRIPT = """
import json, sys
from taskgrasp_core.cli import main
code = 0
try:
    main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
engines = [m for m in ("mujoco", "pybullet") if m in sys.modules]
print(json.dumps({"code": code, "engines": engines}))
"""


@pytest.fixture(scope="module")
def capture_run(tmp_path_factory):
    """``taskgrasp source=capture source.path=<shipped> task=handover`` in a fresh process."""
    run_dir = tmp_path_factory.mktemp("capture_run")
    args = [
        "source=capture",
        f"source.path={SHIPPED}",
        "task=handover",
        f"hydra.run.dir={run_dir}",
    ]
    out = subprocess.run(
        [sys.executable, "-c", _NO_SIM_SCRIPT, *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    report = json.loads(out.stdout.strip().splitlines()[-1])
    return report, run_dir, out.stderr


def test_capture_plans_a_grasp_without_importing_a_simulator(capture_run):
    report, run_dir, stderr = capture_run
    assert report["code"] in (0, None), stderr
    # Neither engine. (pybullet_data, a folder of URDF files, is read for the Panda's hand
    # description by taskgrasp_core.hands; it imports no engine.)
    assert report["engines"] == []
    result = json.loads((run_dir / "result.json").read_text())
    assert result["status"] == "planned" and result["execution"] is None
    assert result["source"] == "capture" and result["executor"] == "none"
    assert result["fusion"] == "psdf" and result["keypoints_source"] == "detector"
    assert result["object"]["class"] == "screwdriver"
    assert result["masks_from"] == "capture"
    assert set(result["depth_faults"]) == {"view0", "view1", "view2", "view3"}


def test_capture_run_writes_what_a_robot_program_needs(capture_run):
    _, run_dir, _ = capture_run
    plan = json.loads((run_dir / "grasp.json").read_text())
    T = np.array(plan["T_world_gripper"])
    T_pre = np.array(plan["T_world_gripper_pregrasp"])
    # The pre-grasp is 10 cm back along the approach axis (gripper z), same orientation.
    assert np.allclose(T_pre[:3, :3], T[:3, :3])
    assert np.allclose(T[:3, 3] - T_pre[:3, 3], 0.10 * T[:3, 2], atol=1e-6)
    # The shipped capture gives the base (identity), so the base-frame poses equal the world's.
    assert np.allclose(plan["T_base_gripper"], T, atol=1e-6)
    from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec

    T_hand = np.array(plan["T_world_hand"])
    assert np.allclose(np.linalg.inv(T_hand) @ T, panda_gripper_spec().T_hand_tcp, atol=1e-5)
    hand = plan["hand"]
    q, q_pre = np.array(hand["joint_positions"]), np.array(hand["pregrasp_joint_positions"])
    # A parallel jaw: both fingers travel alike, and the pre-shape is at least as open.
    assert q.shape == (2,) and q[0] == pytest.approx(q[1]) and np.all(q_pre >= q - 1e-9)
    assert len(hand["amplitudes"]) == len(hand["eigengrasp_names"]) == 1
    score = plan["score"]
    assert {"P1", "P2", "P3", "total"} <= set(score)
    assert plan["cloud"]["points"] > 300
    assert (run_dir / "cloud.ply").stat().st_size > 1000
    img = cv2.imread(str(run_dir / "grasp_on_cloud.png"))
    assert img is not None and img.shape == (480, 1280, 3)
    # Something other than the white background was drawn: the cloud and the red gripper.
    assert (img < 200).any(axis=2).mean() > 0.005
    red = (img[:, :, 2] > 200) & (img[:, :, 1] < 60) & (img[:, :, 0] < 60)
    assert red.sum() > 50


def _compose(*overrides: str):
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, with_default_selection

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        return compose(config_name="config", overrides=with_default_selection(list(overrides)))


def test_simulated_trial_capture_round_trips_to_the_same_cloud(tmp_path):
    from taskgrasp_core.plugins import load_registry

    cfg = _compose("+experiment=smoke", "output.capture=true", "executor=none", "seed=1")
    code = run_config(cfg, tmp_path)
    assert code == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "planned" and result["source"] == "simulator"
    cap = load_capture(tmp_path / "capture")
    assert cap.keypoints_truth is not None and all(cap.depth_std_given)
    registry, _ = load_registry()
    settings = unpack(cfg)
    fusion = registry.create("fusion", settings.fusion.name, settings.fusion.settings, "fusion")
    cloud = fusion.fuse(cap.views)
    ply = (tmp_path / "cloud.ply").read_text().split("end_header\n")[1].split("\n")
    original = np.array([[float(x) for x in row.split()[:3]] for row in ply if row])
    assert abs(len(cloud) - len(original)) <= 0.03 * len(original)
    d_ab, _ = cKDTree(original).query(cloud.points_world)
    d_ba, _ = cKDTree(cloud.points_world).query(original)
    assert 0.5 * (d_ab.mean() + d_ba.mean()) < 2e-4  # Chamfer below 0.2 mm


def test_segmentation_recovers_the_shipped_masks():
    cap = load_capture(SHIPPED)
    seg = segment_views(cap.views, cap.support_z_m, SegmentationSettings())
    assert abs(seg.plane_z_m - 0.01) < 0.002
    for v, m in zip(cap.views, seg.masks, strict=True):
        truth = v.mask & (v.depth_m > 0)
        iou = (m & truth).sum() / (m | truth).sum()
        assert iou > 0.75, (v.camera.name, iou)


def test_segmentation_clusters_only_inside_the_workspace():
    cap = load_capture(SHIPPED)
    x, y = cap.keypoints_truth.positions_world[:, :2].mean(axis=0)
    inside = (x - 0.2, x + 0.2, y - 0.15, y + 0.15)
    seg = segment_views(cap.views, cap.support_z_m, SegmentationSettings(), inside)
    for v, m in zip(cap.views, seg.masks, strict=True):
        assert (m & v.mask).sum() / (m | v.mask).sum() > 0.75, v.camera.name
    # A workspace beside the object: nothing of it is clustered or masked.
    beside = (x + 0.3, x + 0.6, y - 0.15, y + 0.15)
    with pytest.raises(InputError, match="nothing stands on the support plane"):
        segment_views(cap.views, cap.support_z_m, SegmentationSettings(), beside)


def test_a_simulated_hammer_near_the_tray_wall_is_segmented_without_the_wall():
    """canonical_1's hammer rests within a centimetre of a wall: without the tray's floor as
    the workspace, DBSCAN merged the wall with it (8,947 cloud points, 6,651 over 5 mm off
    the hammer, against 2,580 with the simulator's masks)."""
    from taskgrasp_core.geometry import invert, transform_points
    from taskgrasp_plugins.constraints.observe import Observer
    from taskgrasp_plugins.objects.suitability import surface_index

    obs = Observer(sim="mujoco")
    try:
        seen = obs.observe(["object=hammer", "object.instance=canonical_1", "seed=0"])
    finally:
        obs.close()
    assert seen.masks_from == "segmentation"
    P = transform_points(invert(seen.T_world_obj), seen.cloud.points_world)
    _, d = surface_index(seen.object).nearest(P)
    assert 1500 < len(P) < 3500 and np.mean(d > 0.005) < 0.02, (len(P), np.mean(d > 0.005))


def test_a_flat_part_on_the_plane_is_kept_by_its_colour():
    """canonical_1's dustpan lies with its pan flat on the tray: by height alone its masks
    agreed with the simulator's at IoU 0.24-0.33 (the pan went with the plane)."""
    from taskgrasp_plugins.constraints.observe import Observer

    obs = Observer(sim="mujoco")
    try:
        seen = obs.observe(["object=dustpan", "object.instance=canonical_1", "seed=0"])
        flat = obs.observe(
            ["object=dustpan", "object.instance=canonical_1", "seed=0",
             "source.segmentation.colour_distance=0"]
        )  # fmt: skip
    finally:
        obs.close()
    assert len(seen.cloud) > 1.5 * len(flat.cloud)


def _strip_masks(folder: Path) -> None:
    data = json.loads((folder / CAPTURE_FILE).read_text())
    for f in data["frames"]:
        f.pop("mask", None)
    (folder / CAPTURE_FILE).write_text(json.dumps(data))


def test_capture_without_masks_is_segmented_and_planned(tmp_path):
    folder = tmp_path / "capture"
    shutil.copytree(SHIPPED, folder)
    _strip_masks(folder)
    # tool_use: the handle. (Handover seeds on the shaft, whose lowest 4 mm go with the
    # plane; every such candidate failed the table clearance in this capture: no_grasp.)
    cfg = _compose(
        "source=capture",
        f"source.path={folder}",
        "keypoints=oracle",
        "task=tool_use",
        "output.plan=false",
    )
    run_dir = tmp_path / "run"
    assert run_config(cfg, run_dir) == 0
    result = json.loads((run_dir / "result.json").read_text())
    assert result["masks_from"] == "segmentation" and result["status"] == "planned"
    assert result["cloud_points"] > 300


def test_a_broken_capture_exits_with_the_config_code_naming_the_file(tmp_path, capsys):
    folder = tmp_path / "capture"
    shutil.copytree(SHIPPED, folder)
    (folder / "view1_color.png").unlink()
    cfg = _compose("source=capture", f"source.path={folder}", "keypoints=oracle")
    assert run_config(cfg, tmp_path / "run") == EXIT_CONFIG_ERROR
    err = capsys.readouterr().err
    assert "view1_color.png: missing" in err and "frames[1].color" in err
    assert "Traceback" not in err


def test_empty_masks_fail_naming_the_frames(tmp_path, capsys):
    folder = tmp_path / "capture"
    shutil.copytree(SHIPPED, folder)
    for name in ("view0", "view2"):
        cv2.imwrite(str(folder / f"{name}_mask.png"), np.zeros((360, 640), np.uint8))
    cfg = _compose("source=capture", f"source.path={folder}", "keypoints=oracle")
    assert run_config(cfg, tmp_path / "run") == EXIT_CONFIG_ERROR
    err = capsys.readouterr().err
    assert "frames ['view0', 'view2'] are empty" in err


def test_an_object_outside_every_view_fails_naming_the_frames():
    cap = load_capture(SHIPPED)
    # Cameras looking at the empty tray: remove everything above the support plane.
    from taskgrasp_core.segmentation import back_project
    from taskgrasp_core.types import RGBDView

    empty = []
    for v in cap.views:
        pts, flat = back_project(v)
        d = v.depth_m.reshape(-1).copy()
        d[flat[pts[:, 2] > cap.support_z_m + 0.004]] = 0.0
        empty.append(RGBDView(v.camera, v.rgb, d.reshape(v.depth_m.shape), v.mask, v.depth_var_m2))
    with pytest.raises(InputError, match=r"frames \['view0', 'view1'.*outside every view"):
        segment_views(empty, cap.support_z_m, SegmentationSettings())

    from taskgrasp_core.pipeline import check_object_pixels
    from taskgrasp_core.types import Observation

    no_object = [
        RGBDView(v.camera, v.rgb, v.depth_m, np.zeros_like(v.mask), v.depth_var_m2)
        for v in cap.views
    ]
    obs = Observation(no_object, _schema(), cap.support_z_m)
    with pytest.raises(InputError, match=r"outside every view: frames \['view0'"):
        check_object_pixels(obs)


def _schema():
    from taskgrasp_plugins.objects.library import make_screwdriver

    return make_screwdriver().keypoint_schema


def test_source_and_executor_combinations_are_checked():
    with pytest.raises(ConfigError, match="source.path: source=capture needs"):
        unpack(_compose("source=capture"))
    with pytest.raises(ConfigError, match="executor.name: 'simulator' executes"):
        unpack(_compose("source=capture", "source.path=/x", "executor=simulator"))
    with pytest.raises(ConfigError, match="source.masks"):
        unpack(_compose("source=capture", "source.path=/x", "source.masks=maybe"))
    bare = unpack(_compose())
    assert bare.fusion.name == "psdf"  # the paper's fusion is the default (issue 9)
    assert bare.source.name == "simulator" and bare.executor == "simulator"
    cap = unpack(_compose("source=capture", "source.path=/x"))
    assert cap.executor == "none" and cap.keypoints.name == "hourglass"
