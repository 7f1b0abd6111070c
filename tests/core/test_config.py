"""Composition of every config group, the default selection, and errors for bad configs."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from taskgrasp_core.config import unpack, with_default_selection
from taskgrasp_core.errors import ConfigError
from taskgrasp_core.plugins import load_registry

CONF = Path(str(resources.files("taskgrasp_conf")))
GROUPS = sorted(p.name for p in CONF.iterdir() if p.is_dir() and not p.name.startswith("_"))


def test_default_selection_is_appended_only_when_missing():
    assert with_default_selection(["task=pour"]) == ["task=pour", "+gripper=panda", "+sim=mujoco"]
    assert with_default_selection(["+sim=pybullet"]) == ["+sim=pybullet", "+gripper=panda"]
    assert with_default_selection(["sim.timestep_s=0.001"])[-1] == "+sim=mujoco"


def test_card_command_equals_bare_default(compose):
    card = compose("+gripper=panda", "+sim=mujoco", "task=handover")
    bare = compose()
    assert OmegaConf.to_container(card) == OmegaConf.to_container(bare)
    assert card.sim.name == "mujoco" and card.gripper.name == "panda"


def test_other_simulator_leaves_no_default_keys_behind(compose):
    mj = compose()
    pb = compose("+sim=pybullet")
    assert pb.sim.name == "pybullet"
    expected = OmegaConf.load(CONF / "sim" / "pybullet.yaml")
    assert set(pb.sim.keys()) == set(expected.keys())
    assert set(mj.sim.keys()) != set(pb.sim.keys())


@pytest.mark.parametrize("group", GROUPS)
def test_every_option_of_every_group_composes_and_unpacks(compose, group):
    registry, _ = load_registry()
    for option in sorted(p.stem for p in (CONF / group).glob("*.yaml")):
        prefix = "+" if group in ("sim", "gripper", "experiment") else ""
        overrides = [f"{prefix}{group}={option}"]
        if group == "object" and option == "mesh":
            overrides.append("object.spec=some/spec.yaml")
        if group == "source" and option == "capture":
            overrides.append("source.path=some/capture")
        cfg = compose(*overrides)
        settings = unpack(cfg)
        # Provider settings must match the selected plugin's factory signature.
        for choice, kind in (
            (settings.sim, "simulators"),
            (settings.gripper, "grippers"),
            (settings.fusion, "fusion"),
            (settings.keypoints, "keypoints"),
            (settings.sampling, "samplers"),
        ):
            from taskgrasp_core.plugins import check_settings

            factory = registry.factory(kind, choice.name, choice.group)
            check_settings(factory, choice.settings, choice.group)
        if group == "object":
            assert settings.object.name in registry.names("objects")


def test_unknown_key_names_the_key(compose):
    with pytest.raises(ConfigCompositionException) as exc:
        compose("cameras.n_viewz=3")
    assert "n_viewz" in str(exc.value.__cause__ or exc.value)


def test_wrong_type_names_the_key(compose):
    with pytest.raises(ConfigCompositionException) as exc:
        compose("cameras.n_views=four")
    cause = exc.value.__cause__
    assert isinstance(cause, ValidationError | ConfigKeyError)
    assert "cameras.n_views" in str(cause)


def test_unknown_option_lists_valid_choices(compose):
    with pytest.raises(ConfigCompositionException) as exc:
        compose("+sim=gazebo")
    msg = str(exc.value)
    assert "gazebo" in msg and "mujoco" in msg and "pybullet" in msg


def test_unknown_plugin_name_lists_registered(compose):
    cfg = compose("fusion.name=kinectfusion")
    settings = unpack(cfg)
    registry, _ = load_registry()
    with pytest.raises(ConfigError, match=r"fusion: unknown fusion plugin 'kinectfusion'.*tsdf"):
        registry.create("fusion", settings.fusion.name, settings.fusion.settings, "fusion")


def test_unknown_plugin_setting_names_key_and_valid_ones(compose):
    cfg = compose("fusion=tsdf", "+fusion.voxel_size_mm=2")
    settings = unpack(cfg)
    registry, _ = load_registry()
    with pytest.raises(ConfigError, match=r"fusion\.voxel_size_mm: unknown setting.*voxel_size_m"):
        registry.create("fusion", "tsdf", settings.fusion.settings, "fusion")


def test_plugin_setting_of_wrong_type(compose):
    cfg = compose("fusion.voxel_size_m=fine")
    settings = unpack(cfg)
    registry, _ = load_registry()
    with pytest.raises(
        ConfigError, match=r"fusion\.voxel_size_m: expected a finite number in .*, got 'fine'"
    ):
        registry.create("fusion", "tsdf", settings.fusion.settings, "fusion")


def test_bad_ranges_are_rejected(compose):
    with pytest.raises(ConfigError, match="object.yaw_range_deg"):
        unpack(compose("object.yaw_range_deg=[90,-90]"))
    with pytest.raises(ConfigError, match="object.scale_range"):
        unpack(compose("object.scale_range=[0.0,1.0]"))


def test_experiment_overrides_only_what_differs(compose):
    base = compose()
    smoke = compose("+experiment=smoke")
    assert smoke.sampling.refine_iterations < base.sampling.refine_iterations
    assert smoke.task.name == base.task.name


def test_cli_preflight_lists_valid_keys():
    from taskgrasp_core.cli import unknown_key_problem

    problem = unknown_key_problem(with_default_selection(["cameras.n_viewz=3"]))
    assert problem is not None
    assert problem.startswith("cameras.n_viewz: unknown key; valid keys: [")
    assert "'n_views'" in problem
    assert unknown_key_problem(with_default_selection(["cameras.n_views=3"])) is None
    # Syntax errors are left to Hydra's report, not crashed on.
    assert unknown_key_problem(with_default_selection(["seed=[1"])) is None


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("+object.yaw_range=3", r"object\.yaw_range: unknown key; valid keys: \[.*'yaw_range_deg'"),
        ("+foo=1", r"^foo: unknown key; valid keys: \[.*'cameras'"),
        ("+task.model=x", r"task\.model: unknown key; valid keys: \['also_judge', 'name'\]"),
    ],
)
def test_keys_appended_with_plus_are_checked(compose, override, message):
    with pytest.raises(ConfigError, match=message):
        unpack(compose(override))


def test_filters_as_list_or_mapping(compose):
    assert unpack(compose()).filters == {
        "table_clearance": {"clearance_m": 0.003, "fingertip_clearance_m": -0.001}
    }
    from taskgrasp_core.config import _filters

    assert _filters(["table_clearance"]) == {"table_clearance": {}}  # a user file's list form
    dropped = unpack(compose("~sampling.filters.table_clearance"))
    assert dropped.filters == {}
    with pytest.raises(
        ConfigError, match=r"sampling\.filters\.table_clearance: expected a mapping"
    ):
        unpack(compose("sampling.filters.table_clearance=3"))


def test_task_model_settings_are_checked(compose):
    from taskgrasp_core.config import unpack

    s = unpack(compose())
    assert s.seeds == "task" and s.task_model is not None and s.task_model.name == "spherical_gmm"
    assert unpack(compose("constraints=baseline")).seeds == "uniform"
    with pytest.raises(
        ConfigError, match=r"constraints\.seeds: expected one of \['task', 'uniform'\]"
    ):
        unpack(compose("constraints.seeds=random"))
    with pytest.raises(ConfigError, match=r"constraints\.seeds: 'task' draws seeds from a task"):
        unpack(compose("constraints.task_model=null"))
    with pytest.raises(ConfigError, match=r"constraints\.model: 'cup/pour' names a task model"):
        unpack(
            compose(
                "constraints=baseline", "constraints.task_model=null", "constraints.model=cup/pour"
            )
        )
    assert unpack(compose("task.also_judge=[handover,tool_use]")).also_judge == (
        "handover",
        "tool_use",
    )


@pytest.mark.parametrize("experiment", ["table1", "table1_baseline"])
def test_table_one_sweeps_no_exemplar_object(experiment):
    """Table I is measured on objects no task model was fitted on: no swept instance is a
    shipped exemplar's (every one is canonical_0), and the random draw is not seed 0."""
    import yaml

    from taskgrasp_plugins.constraints.exemplar import EXEMPLARS_DIR

    conf = Path(__file__).resolve().parents[2] / "conf" / "experiment" / f"{experiment}.yaml"
    data = yaml.safe_load(conf.read_text())
    params = data["hydra"]["sweeper"]["params"]
    instances = set(str(params["object.instance"]).split(","))
    exemplar_objects = {
        (d["source"]["object"], d["source"]["instance"])
        for d in (yaml.safe_load(p.read_text()) for p in EXEMPLARS_DIR.glob("*.yaml"))
    }
    classes = str(params["object"]).split(",")
    assert not {(c, i) for c in classes for i in instances} & exemplar_objects
    assert "random" not in instances or data["object"]["seed"] != 0
