"""grasp.json: the poses a robot program executes, checked on a record made by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from taskgrasp_core.geometry import invert, make_pose, rot_z
from taskgrasp_core.plan_outputs import plan_dict, taskgrasp_trial_finished
from taskgrasp_core.records import TrialRecord
from taskgrasp_core.types import KeypointSchema, Observation, ScoredGrasp
from taskgrasp_plugins.grippers.panda_spec import FINGER_MAX_M, panda_grasp, panda_gripper_spec


def _record(compose, T_world_base) -> TrialRecord:
    from taskgrasp_core.config import unpack

    settings = unpack(compose("executor=none", "execution.pregrasp_offset_m=0.07"))
    record = TrialRecord(settings)
    schema = KeypointSchema("screwdriver", ("a", "b"), ((0, 1),))
    record.observation = Observation((), schema, 0.01, T_world_base=T_world_base, source="t")
    # A top-down grasp: approach (gripper z) along world -z, 5 cm above the floor.
    R = np.diag([1.0, -1.0, -1.0])
    T = make_pose(R, (0.5, 0.1, 0.05))
    g = panda_grasp(T, 0.03, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), 0.05)
    record.best = ScoredGrasp(g, {"contact_angle": 0.5, "task": 0.25}, 0.4)
    record.criterion_symbols = {"contact_angle": "P1", "task": "P3"}
    record.gripper_spec = panda_gripper_spec()
    record.status = "planned"
    return record


def test_poses_pregrasp_base_frame_and_opening(compose, tmp_path):
    T_world_base = make_pose(rot_z(np.pi / 2), (0.2, -0.1, 0.0))
    record = _record(compose, T_world_base)
    taskgrasp_trial_finished(record=record, run_dir=tmp_path)
    plan = json.loads((tmp_path / "grasp.json").read_text())
    assert plan == json.loads(json.dumps(plan_dict(record)))
    T = np.array(plan["T_world_gripper"])
    # Pre-grasp 7 cm back along the approach axis: 7 cm higher for a top-down grasp.
    pre = np.array(plan["T_world_gripper_pregrasp"])
    assert np.allclose(pre[:3, 3], T[:3, 3] + [0, 0, 0.07]) and np.allclose(pre[:3, :3], T[:3, :3])
    spec = panda_gripper_spec()
    assert np.allclose(plan["T_world_hand"], T @ invert(spec.T_hand_tcp), atol=1e-6)
    assert np.allclose(plan["T_base_gripper"], invert(T_world_base) @ T, atol=1e-6)
    assert np.allclose(
        plan["T_base_hand_pregrasp"],
        invert(T_world_base) @ pre @ invert(spec.T_hand_tcp),
        atol=1e-6,
    )
    hand = plan["hand"]
    # The Panda's fingers each travel half the opening; its amplitude closes from fully open.
    assert hand["joint_positions"] == [pytest.approx(0.015), pytest.approx(0.015)]
    assert hand["pregrasp_joint_positions"] == [pytest.approx(0.025), pytest.approx(0.025)]
    assert hand["amplitudes"] == [pytest.approx(FINGER_MAX_M - 0.015)]
    assert hand["pregrasp_amplitudes"] == [pytest.approx(FINGER_MAX_M - 0.025)]
    assert len(hand["joint_names"]) == 2 and len(hand["eigengrasp_names"]) == 1
    assert plan["score"]["P1"] == 0.5 and plan["score"]["total"] == 0.4
    assert plan["status"] == "planned" and plan["executor"] == "none"
    assert (tmp_path / "result.json").exists() is False  # this observer writes only its own


def test_no_base_no_base_frame_poses(compose):
    plan = plan_dict(_record(compose, None))
    assert plan is not None and plan["T_world_base"] is None
    assert not [k for k in plan if k.startswith("T_base_")]


def test_an_open_pre_shape_is_written_as_the_hands_open_posture(compose):
    record = _record(compose, None)
    g = record.best.grasp
    import dataclasses

    record.best = dataclasses.replace(
        record.best,
        grasp=dataclasses.replace(g, pregrasp_amplitudes=None, pregrasp_joint_positions=None),
    )
    hand = plan_dict(record)["hand"]
    spec = panda_gripper_spec()
    assert np.allclose(hand["pregrasp_amplitudes"], spec.open_amplitudes())
    assert np.allclose(hand["pregrasp_joint_positions"], spec.posture(spec.open_amplitudes()))
