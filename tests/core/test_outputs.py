"""The result.json observer, called through its hook on a record made by hand."""

from __future__ import annotations

import json

import numpy as np

from taskgrasp_core.outputs import result_dict, taskgrasp_trial_finished
from taskgrasp_core.records import KEYPOINTS_FROM_TRUTH, TrialRecord
from taskgrasp_core.types import Keypoints3D, KeypointSchema, Observation, ScoredGrasp
from taskgrasp_plugins.grippers.panda_spec import panda_grasp


def _record(compose) -> TrialRecord:
    from taskgrasp_core.config import unpack

    settings = unpack(compose("output.scene_png=false", "output.cloud_ply=false"))
    record = TrialRecord(settings)
    truth = Keypoints3D(("a", "b"), np.array([[0, 0, 0], [0.1, 0, 0]]), ((0, 1),), np.ones(2))
    record.observation = Observation((), KeypointSchema("x", ("a", "b"), ((0, 1),)), 0.0, truth)
    record.keypoints = Keypoints3D(
        ("a",), np.array([[0.001, 0, 0]]), (), np.array([0.7]), {"b": "seen in one view"}
    )
    record.keypoints_source = KEYPOINTS_FROM_TRUTH
    g = panda_grasp(np.eye(4), 0.02, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    record.best = ScoredGrasp(g, {"contact_angle": 0.5, "task": 0.25, "mine": None}, 0.4)
    record.criterion_symbols = {"contact_angle": "P1", "task": "P3", "mine": "mine"}
    record.status = "ok"
    return record


def test_trial_finished_writes_the_record(compose, tmp_path):
    record = _record(compose)
    taskgrasp_trial_finished(record=record, run_dir=tmp_path)
    result = json.loads((tmp_path / "result.json").read_text())
    assert result == json.loads(json.dumps(result_dict(record), default=str))
    # Each criterion under the symbol its plugin declares; the core names none.
    assert result["score"]["P1"] == 0.5 and result["score"]["P3"] == 0.25
    assert result["score"]["mine"] is None and result["score"]["by_criterion"]["task"] == 0.25
    assert result["keypoints_source"] == "ground_truth"
    assert result["keypoints"] == {"a": [0.001, 0.0, 0.0]}
    assert result["keypoints_truth"] == {"a": [0.0, 0.0, 0.0], "b": [0.1, 0.0, 0.0]}
    assert result["keypoints_missing"] == {"b": "seen in one view"}
    assert result["keypoints_confidence"] == {"a": 0.7}
    assert result["schema_version"] == 5
