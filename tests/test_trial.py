"""End-to-end trials: the smoke trial on MuJoCo, the result.json schema, failures, sweeps."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taskgrasp_core.cli import EXIT_CONFIG_ERROR, run_config
from taskgrasp_core.config import unpack
from taskgrasp_core.pipeline import run_trial
from taskgrasp_core.plugins import build_registry, discover

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def _keys(d: dict, *names: str) -> None:
    missing = [n for n in names if n not in d]
    assert not missing, f"result.json lacks {missing}"


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, with_default_selection

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=with_default_selection(["+experiment=smoke", "seed=0"]),
        )
    run_dir = tmp_path_factory.mktemp("smoke")
    code = run_config(cfg, run_dir)
    return code, run_dir


def test_smoke_trial_on_mujoco_writes_every_output(smoke_run):
    code, run_dir = smoke_run
    assert code == 0
    result = json.loads((run_dir / "result.json").read_text())
    _keys(
        result,
        "object",
        "task",
        "sim",
        "gripper",
        "seed",
        "grasp",
        "score",
        "execution",
        "task_suitable",
        "timings_s",
    )
    assert result["sim"] == "mujoco" and result["gripper"] == "panda"
    assert result["object"]["class"] == "screwdriver" and result["task"] == "handover"
    assert result["status"] == "ok"
    g = result["grasp"]
    T = np.array(g["T_world_gripper"])
    assert T.shape == (4, 4) and np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-5)
    assert 0 < sum(g["joint_positions"]) <= 0.08  # the opening between the pads
    assert np.array(g["contacts_world"]).shape == (2, 3)
    assert np.array(g["contact_normals_world"]).shape == (2, 3)
    s = result["score"]
    _keys(s, "P1", "P2", "P3", "total")
    # The default is the paper's method: P3 from the task model, weights 0.25/0.25/0.5.
    assert 0.0 <= s["P3"] <= 1.0
    assert s["total"] == pytest.approx(0.25 * s["P1"] + 0.25 * s["P2"] + 0.5 * s["P3"])
    tm = result["task_model"]
    assert tm["model"] == "screwdriver/handover" and tm["seeds"] == "task"
    # The default detects the keypoints in the images; the truth is written beside them.
    assert result["keypoints_source"] == "detector"
    assert set(result["keypoints_truth"]) == {"handle_start", "handle_end", "tip"}
    for name, xyz in result["keypoints"].items():
        err = np.linalg.norm(np.subtract(xyz, result["keypoints_truth"][name]))
        assert err < 0.015, (name, err)
    assert result["judgements"]["handover"]["suitable"] == result["task_suitable"]
    # No simulator truth on the default path: the masks are segmented from the depth (their
    # agreement with the simulator's is recorded), the verdict reads the engine's contacts,
    # and the object is not the one the task model's exemplar was made of.
    assert result["masks_from"] == "segmentation"
    assert set(result["mask_iou"]) == {"view0", "view1", "view2", "view3"}
    assert all(0.7 < iou <= 1.0 for iou in result["mask_iou"].values()), result["mask_iou"]
    assert result["config"]["sim"]["depth_noise"]["variance_from"] == "measured"
    assert result["contacts_from"] in ("engine", "none")
    if result["contacts_from"] == "engine":
        assert len(result["execution"]["finger_contacts_obj"]) > 0
    exemplar = tm["exemplar"]
    assert (exemplar["object"], exemplar["instance"]) == ("screwdriver", "canonical_0")
    assert result["object"]["instance"] == "canonical_1"
    ex = result["execution"]
    _keys(ex, "stable", "final_height_m")
    assert isinstance(ex["stable"], bool)
    for stage in ("scene", "render", "fusion", "keypoints", "grasp_generation", "execution"):
        assert result["timings_s"][stage] >= 0
    assert ex["phase_times_s"]["hold"] == pytest.approx(10.0, abs=0.05)
    # cloud.ply is a valid PLY with a score per vertex; scene.png is an image.
    ply = (run_dir / "cloud.ply").read_text().splitlines()
    n = int(next(line for line in ply if line.startswith("element vertex")).split()[-1])
    assert n == result["cloud_points"] and "property float score" in ply
    import cv2

    img = cv2.imread(str(run_dir / "scene.png"))
    assert img is not None and img.shape[0] > 100


def test_simulator_masks_are_an_ablation_and_a_capture_mode_is_refused(compose):
    from taskgrasp_core.errors import ConfigError

    assert unpack(compose()).source.masks == "segment"
    assert unpack(compose("source.masks=simulator")).source.masks == "simulator"
    with pytest.raises(ConfigError, match=r"source.masks: expected one of \['auto', 'segment', "):
        unpack(compose("source.masks=capture"))


def test_a_grasp_the_engine_saw_no_contact_for_is_never_suitable():
    """The judge reads the engine's contacts only: the plan's own contacts, which lie on the
    right part, must not make a grasp suitable when the engine reports no finger touching."""
    from taskgrasp_core.pipeline import judge_tasks
    from taskgrasp_core.records import TrialRecord
    from taskgrasp_core.types import NO_CONTACT_AT_THE_END, ExecutionResult
    from taskgrasp_plugins.objects.library import make_screwdriver

    class Scene:
        T_world_obj = np.eye(4)

    pm, _ = discover()
    obj = make_screwdriver(instance="canonical_1")
    shaft = obj.keypoints_obj[obj.keypoint_names.index("tip")]
    record = TrialRecord(settings=None)  # type: ignore[arg-type]
    record.object, record.scene = obj, Scene()  # type: ignore[assignment]
    record.execution = ExecutionResult(stable=True, final_height_m=0.1)
    verdicts = judge_tasks(pm, record, ("handover", "tool_use", "cut"))
    assert record.contacts_from == "none"
    assert verdicts["cut"] is None  # no judge knows the task
    for task in ("handover", "tool_use"):
        assert not verdicts[task].suitable and verdicts[task].reason == NO_CONTACT_AT_THE_END
    record.execution = ExecutionResult(
        stable=True, final_height_m=0.1, finger_contacts_obj=np.array([shaft, shaft])
    )
    verdicts = judge_tasks(pm, record, ("handover",))
    assert record.contacts_from == "engine" and verdicts["handover"].suitable


def test_a_failing_stage_still_writes_result_json(tmp_path, compose):
    settings = unpack(compose("+experiment=smoke", "sim.max_reach_m=0.1"))
    pm, infos = discover()
    record = run_trial(settings, build_registry(pm, infos), pm, tmp_path)
    assert record.status == "error" and record.error_stage == "scene"
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "error" and "reach" in result["error"]
    assert result["execution"] is None


def test_bad_plugin_setting_is_a_config_error(tmp_path, compose):
    code = run_config(compose("+gripper.max_force=5"), tmp_path)
    assert code == EXIT_CONFIG_ERROR
    result = json.loads((tmp_path / "result.json").read_text())
    assert "gripper.max_force: unknown setting" in result["error"]


def _cli(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(VENV_BIN / "taskgrasp"), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, **(env or {})},
    )


@pytest.mark.slow
def test_card_command_runs_a_trial(tmp_path):
    out = _cli(
        "+gripper=panda",
        "+sim=mujoco",
        "task=handover",
        "+experiment=smoke",
        f"hydra.run.dir={tmp_path}",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads((tmp_path / "result.json").read_text())["status"] == "ok"


def test_thirdparty_plugin_installs_and_is_selectable(tmp_path):
    pkg = REPO / "examples" / "thirdparty-plugin"
    pip = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
    subprocess.run([*pip, str(pkg)], check=True, capture_output=True, timeout=300)
    try:
        listing = subprocess.run(
            [str(VENV_BIN / "taskgrasp-plugins")], capture_output=True, text=True, timeout=120
        )
        assert "approach_filter  [loaded]" in listing.stdout
        assert "filters: approach_cone" in listing.stdout
        out = _cli(
            "+experiment=smoke",
            "sampling.n_seeds=5",
            "output.scene_png=false",
            "+sampling.filters.approach_cone={max_angle_deg: 30}",
            f"hydra.run.dir={tmp_path}",
            cwd=tmp_path,
        )
        assert out.returncode == 0, out.stderr
        result = json.loads((tmp_path / "result.json").read_text())
        filters = result["config"]["sampling"]["filters"]
        assert filters == {
            "table_clearance": {"clearance_m": 0.003, "fingertip_clearance_m": -0.001},
            "approach_cone": {"max_angle_deg": 30},
        }
        if result["grasp"] is not None:
            approach = np.array(result["grasp"]["T_world_gripper"])[:3, 2]
            assert approach @ np.array([0, 0, -1.0]) >= np.cos(np.radians(30)) - 1e-6
        blocked = _cli(
            "+experiment=smoke",
            "+sampling.filters.approach_cone={}",
            f"hydra.run.dir={tmp_path / 'b'}",
            cwd=tmp_path,
            env={"TASKGRASP_BLOCK_PLUGINS": "approach_filter"},
        )
        assert blocked.returncode == EXIT_CONFIG_ERROR
        assert "unknown filters plugin 'approach_cone'" in blocked.stderr
    finally:
        subprocess.run(
            [sys.executable, "-m", "pip", "uninstall", "-y", "-q", "taskgrasp-approach-filter"],
            capture_output=True,
            timeout=300,
        )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["object.instance=canonical_9"], "unknown instance 'canonical_9'; valid: ['canonical_0'"),
        (["object=mesh"], "object.spec: required for object 'mesh'"),
        (["object=mesh", "object.spec=/no/such/spec.yaml"], "file not found: /no/such/spec.yaml"),
    ],
)
def test_bad_object_choice_is_a_config_error(tmp_path, compose, overrides, message):
    code = run_config(compose(*overrides), tmp_path)
    assert code == EXIT_CONFIG_ERROR
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "error" and result["error_stage"] == "object"
    assert message in result["error"]


def test_smoke_trial_on_pybullet_has_the_same_contract(tmp_path, compose):
    code = run_config(
        compose("+sim=pybullet", "+experiment=smoke", "output.scene_png=false"),
        tmp_path,
    )
    assert code == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["sim"] == "pybullet" and result["status"] == "ok"
    assert isinstance(result["execution"]["stable"], bool)
    assert result["execution"]["phase_times_s"]["hold"] == pytest.approx(10.0, abs=0.05)
    assert set(result["timings_s"]) >= {
        "scene",
        "render",
        "fusion",
        "grasp_generation",
        "execution",
    }


def test_a_stage_entered_twice_accumulates_its_time(monkeypatch):
    from taskgrasp_core import pipeline

    ticks = iter([0.0, 1.0, 5.0, 7.5])
    monkeypatch.setattr(pipeline.time, "perf_counter", lambda: next(ticks))
    record = pipeline.TrialRecord(settings=None)  # type: ignore[arg-type]
    for _ in range(2):
        with pipeline._stage(record, "picture"):
            pass
    assert record.timings_s["picture"] == pytest.approx(1.0 + 2.5)
