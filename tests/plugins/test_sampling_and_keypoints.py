"""The registered sampler, filters and keypoint providers, through their hooks; the planner's
one array for seed weights and P3; the oracle's named route to the truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.protocols import GroundTruthKeypoints, KeypointDetector
from taskgrasp_core.types import Keypoints3D, KeypointSchema, Observation, SurfaceCloud
from taskgrasp_plugins.constraints.criteria import taskgrasp_register_grasp_filters
from taskgrasp_plugins.grippers.panda_spec import panda_grasp
from taskgrasp_plugins.grippers.sampling import taskgrasp_register_samplers
from taskgrasp_plugins.keypoints.oracle import taskgrasp_register_keypoint_detectors

SCHEMA = KeypointSchema("screwdriver", ("handle_start", "handle_end", "tip"), ((0, 1), (1, 2)))


def _truth(names=SCHEMA.names) -> Keypoints3D:
    pos = np.array([[0.0, 0, 0.02], [0.1, 0, 0.02], [0.2, 0, 0.01]])[: len(names)]
    links = tuple(link for link in SCHEMA.links if max(link) < len(names))
    return Keypoints3D(tuple(names), pos, links, np.ones(len(names)))


def _line_cloud(n: int = 200) -> SurfaceCloud:
    x = np.linspace(0.0, 0.2, n)
    pts = np.stack([x, np.zeros(n), np.full(n, 0.02)], axis=1)
    return SurfaceCloud(pts, np.tile([0, 0, 1.0], (n, 1)), np.zeros(n), np.zeros(n))


def test_oracle_is_a_ground_truth_provider_not_a_detector():
    oracle = taskgrasp_register_keypoint_detectors()["oracle"]()
    assert isinstance(oracle, GroundTruthKeypoints) and not isinstance(oracle, KeypointDetector)
    kp = oracle.from_truth(_truth(), SCHEMA)
    assert kp.names == SCHEMA.names and np.allclose(kp.positions_world, _truth().positions_world)
    with pytest.raises(InputError, match=r"ground truth has keypoints \['handle_start'\]"):
        oracle.from_truth(_truth(("handle_start",)), SCHEMA)
    with pytest.raises(ConfigError, match="noise_std_m"):
        taskgrasp_register_keypoint_detectors()["oracle"](noise_std_m=-1.0)


def test_the_truth_reaches_only_the_named_route():
    from taskgrasp_core.pipeline import locate_keypoints

    class Peeking:
        def detect(self, views, schema):
            # A detector sees views and schema: nothing else is passed.
            return Keypoints3D.from_schema(schema, {"handle_start": [0, 0, 0]})

    obs = Observation((), SCHEMA, 0.0, keypoints_truth=_truth(), source="sim:test")
    kp, source = locate_keypoints(Peeking(), obs)
    assert source == "detector" and kp.names == ("handle_start",)
    assert set(kp.missing) == {"handle_end", "tip"}
    oracle = taskgrasp_register_keypoint_detectors()["oracle"]()
    kp, source = locate_keypoints(oracle, obs)
    assert source == "ground_truth" and kp.names == SCHEMA.names
    with pytest.raises(InputError, match="'capture' does not have"):
        locate_keypoints(oracle, replace(obs, keypoints_truth=None, source="capture"))


def test_seed_weights_and_p3_read_one_array():
    """The planner hands the task model's T_i to the sampler and to the scoring context."""
    from taskgrasp_core.pipeline import Planner, plan
    from taskgrasp_core.records import TrialRecord
    from taskgrasp_core.types import Generation, TaskScores

    cloud = _line_cloud()
    values = np.linspace(0.0, 1.0, len(cloud))
    seen: dict[str, object] = {}

    class Fusion:
        def fuse(self, views):
            return cloud

    class Model:
        def point_scores(self, cloud, keypoints, object_class, task):
            return TaskScores(values, f"{object_class}/{task}")

    class Sampler:
        def generate(self, cloud, gripper, support_z_m, seed_weights, score, accept, rng):
            seen["weights"] = seed_weights
            seen["context"] = score.context.point_scores
            return Generation((), None, 0, 0)

    class Gripper:
        spec = None

    planner = Planner(
        fusion=Fusion(),
        keypoints=taskgrasp_register_keypoint_detectors()["oracle"](),
        task_model=Model(),
        task_model_required=True,
        gripper=Gripper(),  # type: ignore[arg-type]
        sampler=Sampler(),  # type: ignore[arg-type]
        criteria={},
        weights={},
        filters={},
        seeds_from_task=True,
    )
    record = TrialRecord(settings=None)  # type: ignore[arg-type]
    obs = Observation((), SCHEMA, 0.0, keypoints_truth=_truth())
    plan(record, planner, obs, "handover", np.random.default_rng(0))
    assert seen["weights"] is seen["context"] is record.task_scores.values
    assert record.task_scores.model == "screwdriver/handover"
    assert record.keypoints_source == "ground_truth"


def test_seeds_follow_the_task_scores():
    sampler = taskgrasp_register_samplers()["seeds"]()
    cloud = _line_cloud()
    w = np.zeros(len(cloud))
    w[:50] = 1.0
    seeds = sampler.draw_seeds(cloud, w, np.random.default_rng(0))
    assert len(seeds) == 45 and np.all(seeds < 50) and len(set(seeds.tolist())) == 45
    again = sampler.draw_seeds(cloud, w, np.random.default_rng(1), exclude=seeds)
    # Only 5 weighted points were not drawn: the next round draws among them (with repeats).
    assert set(again.tolist()) <= set(range(50)) - set(seeds.tolist())


def test_more_rounds_of_seeds_when_few_candidates_pass():
    sampler_cls = taskgrasp_register_samplers()["seeds"]
    cloud = _line_cloud()

    class Jaw:
        seed_point_tcp = np.array([0.0, 0.04, 0.0])

        def close_on(self, cloud, T, support_z_m):
            c = T[:3, 3][None]
            return panda_grasp(T, 0.01, c, np.array([[0, 0, 1.0]]), np.array([[0, 0, -1.0]]))

    def score(g):
        from taskgrasp_core.types import ScoredGrasp

        return ScoredGrasp(g, {}, 0.0)

    rounds = []

    def accept(g):
        rounds.append(g.seed_index)
        return False  # nothing passes: every round is drawn

    gen = sampler_cls(min_accepted=5, max_rounds=3, refine_iterations=0).generate(
        cloud, Jaw(), 0.0, None, score, accept, np.random.default_rng(0)
    )
    assert gen.n_seeds == 135 and gen.best is None
    assert len(set(rounds)) == 135  # no point drawn twice across the rounds
    gen = sampler_cls(min_accepted=0, refine_iterations=0).generate(
        cloud, Jaw(), 0.0, None, score, lambda g: True, np.random.default_rng(0)
    )
    assert gen.n_seeds == 45  # the paper's single round
    with pytest.raises(ConfigError, match="max_rounds"):
        sampler_cls(max_rounds=0)


def test_registered_table_filter_rejects_a_hand_below_the_support():
    from taskgrasp_core.geometry import make_pose
    from taskgrasp_core.scoring import ScoringContext
    from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec

    table = taskgrasp_register_grasp_filters()["table_clearance"](clearance_m=0.003)
    cloud = _line_cloud()
    ctx = ScoringContext(cloud, panda_gripper_spec(), 0.0, "handover", "screwdriver")
    down = np.diag([1.0, -1.0, -1.0])  # approach (z) pointing down

    def grasp(z):
        c = np.array([[0.1, 0.0, z]])
        return panda_grasp(make_pose(down, (0.1, 0.0, z)), 0.01, c, c * 0 + [0, 0, 1], c * 0)

    assert table(grasp(0.05), ctx) is True
    assert table(grasp(0.005), ctx) is False  # fingertips would reach below the tray floor


def test_underflowed_task_scores_are_never_seeds():
    """T_i of 1e-40 on a forbidden part is a zero: later rounds stop instead of seeding it."""
    sampler = taskgrasp_register_samplers()["seeds"]()
    cloud = _line_cloud()
    w = np.full(len(cloud), 1e-40)
    w[:60] = 1.0
    first = sampler.draw_seeds(cloud, w, np.random.default_rng(0))
    assert np.all(first < 60)
    second = sampler.draw_seeds(cloud, w, np.random.default_rng(1), exclude=first)
    assert len(second) == 15 and np.all(second < 60)  # the 15 weighted points left
    both = np.concatenate([first, second])
    assert len(sampler.draw_seeds(cloud, w, np.random.default_rng(2), exclude=both)) == 0
