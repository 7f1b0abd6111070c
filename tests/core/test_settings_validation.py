"""Settings checked where they enter: the helper's rules, and each probe of issue 11.

Every probe that once passed into a library unchecked (integer TSDF settings reaching Open3D,
``k_variation=1``, NaN, ``block_count=100000``, a negative hold, ``seed=-1``, an unknown task)
now ends in a ConfigError naming the full key, the value and the valid range, and through the
console script in exit code 2.
"""

from __future__ import annotations

import doctest
import math
from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np
import pytest
from plugin_params import registered
from synthetic import sphere_views

from taskgrasp_core import validation
from taskgrasp_core.cli import EXIT_CONFIG_ERROR, main, run_config, unknown_key_problem
from taskgrasp_core.config import unpack
from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.pipeline import check_tasks, check_trial_settings, class_tasks
from taskgrasp_core.plugins import load_registry
from taskgrasp_core.types import ExecutionProtocol, RGBDView, SceneLayout
from taskgrasp_core.validation import Range, check_arguments, check_value, checked

FUSIONS = registered("fusion")  # every fusion plugin, from the registry


@pytest.fixture(scope="module")
def registry_pm():
    return load_registry()


# --------------------------------------------------------------------------------------------
# The helper
# --------------------------------------------------------------------------------------------


def test_doctests_of_the_helper_hold():
    result = doctest.testmod(validation)
    assert result.attempted >= 4 and result.failed == 0


def test_int_is_accepted_and_converted_for_float():
    out = check_value(6, Annotated[float, Range(1, 32)], "fusion.trunc_voxel_multiplier")
    assert out == 6.0 and type(out) is float


@pytest.mark.parametrize("bad", [True, "6", None, [6.0], {"a": 1}])
def test_bool_str_and_others_are_refused_for_a_number(bad):
    with pytest.raises(ConfigError, match=r"^x\.f: expected a finite number in \[1, 32\]"):
        check_value(bad, Annotated[float, Range(1, 32)], "x.f")


@pytest.mark.parametrize(
    "bound", [Range(0), Range(high=0), Range(0, 1), Range(0, 1, True, True), Range()]
)
def test_nan_and_infinity_fail_every_bound(bound):
    assert math.nan not in bound
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ConfigError, match=r"^k: expected a finite number"):
            check_value(bad, Annotated[float, bound], "k")


def test_ints_refuse_floats_and_bools():
    with pytest.raises(ConfigError, match=r"k: expected an integer in \[3, 256\], got 16\.0"):
        check_value(16.0, Annotated[int, Range(3, 256)], "k")
    with pytest.raises(ConfigError, match=r"got True"):
        check_value(True, int, "k")
    assert check_value(16, Annotated[int, Range(3, 256)], "k") == 16


def test_range_ends_open_and_closed():
    r = Range(0, 1, low_open=True)
    assert 0.0 not in r and 1e-9 in r and 1.0 in r and 1.0 + 1e-9 not in r
    assert str(r) == "(0, 1]" and str(Range(low=3)) == "[3, inf)" and str(Range()) == "(-inf, inf)"
    with pytest.raises(ConfigError, match=r"k: expected a finite number in \(0, 1\] \(why\)"):
        check_value(0.0, Annotated[float, Range(0, 1, low_open=True, why="why")], "k")


def test_sequences_mappings_optionals_and_literals():
    hint = Annotated[tuple[float, float], Range(0, 10)]
    assert check_value([1, 2.5], hint, "k") == (1.0, 2.5)
    with pytest.raises(ConfigError, match=r"^k\[1\]: expected a finite number in \[0, 10\]"):
        check_value([1, 11], hint, "k")
    with pytest.raises(ConfigError, match=r"^k: expected a list of 2 values"):
        check_value([1, 2, 3], hint, "k")
    with pytest.raises(ConfigError, match=r"^k: expected a list"):
        check_value("ab", Sequence[float], "k")
    with pytest.raises(ConfigError, match=r"^k\.a: expected a finite number in \[0, 1\]"):
        check_value({"a": 2}, dict[str, Annotated[float, Range(0, 1)]], "k")
    opt = Annotated[float, Range(0, 1, low_open=True)] | None
    assert check_value(None, opt, "k") is None and check_value(1, opt, "k") == 1.0
    with pytest.raises(ConfigError, match=r"^k: expected a finite number in \(0, 1\]"):
        check_value(0, opt, "k")
    with pytest.raises(ConfigError, match=r"^k: expected one of \['cpu', 'cuda'\], got 'tpu'"):
        check_value("tpu", Literal["cpu", "cuda"], "k")


def test_checked_constructor_converts_and_names_the_prefix():
    class Thing:
        @checked("group")
        def __init__(self, *, size_m: Annotated[float, Range(0, 1)] = 0.5) -> None:
            self.size_m = size_m

    assert type(Thing(size_m=1).size_m) is float
    with pytest.raises(ConfigError, match=r"^group\.size_m: expected a finite number in \[0, 1\]"):
        Thing(size_m=2)
    assert check_arguments(Thing, {"size_m": 0}, "p") == {"size_m": 0.0}


# --------------------------------------------------------------------------------------------
# The probes of issue 11, through the config as a user writes it
# --------------------------------------------------------------------------------------------

PROBES = [
    ("fusion.k_variation=1", r"^fusion\.k_variation: expected an integer in \[3, 256\], got 1$"),
    ("fusion.block_count=100000", r"^fusion\.block_count: expected an integer in \[1, 26214\] "),
    ("fusion.voxel_size_m=nan", r"^fusion\.voxel_size_m: expected a finite number in "),
    ("fusion.depth_max_m=-1", r"^fusion\.depth_max_m: expected a finite number in \(0, 10\]"),
    ("execution.hold_time_s=-1", r"^execution\.hold_time_s: expected .* in \(0, 600\], got -1"),
    ("execution.hold_time_s=0", r"^execution\.hold_time_s: "),
    ("execution.lift_height_m=nan", r"^execution\.lift_height_m: "),
    ("execution.success_min_raise_m=0.2", r"^execution\.success_min_raise_m: 0\.2 is above "),
    ("seed=-1", r"^seed: expected an integer in \[0, 4294967295\], got -1$"),
    ("object.xy_jitter_m=-0.1", r"^object\.xy_jitter_m: expected .* in \[0, 0\.2\], got -0\.1$"),
    ("object.scale_range=[0,1]", r"^object\.scale_range\[0\]: expected .* in \(0, 10\]"),
    ("object.yaw_range_deg=[90,-90]", r"^object\.yaw_range_deg\[0\]: 90 is above "),
    ("cameras.width_px=100000", r"^cameras\.width_px: expected an integer in \[16, 4096\]"),
    ("sampling.n_seeds=0", r"^sampling\.n_seeds: "),
    ("sampling.rotations_deg=[0,nan]", r"^sampling\.rotations_deg\[1\]: "),
    ("gripper.max_force_n=-5", r"^gripper\.max_force_n: "),
    ("sim.timestep_s=nan", r"^sim\.timestep_s: expected a finite number in \(0, 0\.05\], got nan$"),
    ("constraints.weights.task=-1", r"^constraints\.weights\.task: "),
    ("constraints.criteria.contact_angle.cone_angle_deg=180", r"^constraints\.criteria\.contact"),
    ("sampling.filters.table_clearance.clearance_m=nan", r"^sampling\.filters\.table_clearance"),
    ("keypoints=hourglass keypoints.device=tpu", r"^keypoints\.device: expected one of"),
    ("keypoints=hourglass keypoints.min_views=1", r"^keypoints\.min_views: "),
]


@pytest.mark.parametrize("overrides,message", PROBES, ids=[p[0] for p in PROBES])
def test_probe_is_refused_naming_key_value_and_range(compose, registry_pm, overrides, message):
    registry, _ = registry_pm
    with pytest.raises(ConfigError, match=message):
        check_trial_settings(unpack(compose(*overrides.split())), registry)


def test_integer_tsdf_settings_reach_open3d_as_floats(compose, registry_pm):
    """``fusion.trunc_voxel_multiplier=6`` (int) once reached Open3D as a TypeError."""
    registry, _ = registry_pm
    settings = unpack(
        compose("fusion=tsdf", "fusion.trunc_voxel_multiplier=6", "fusion.depth_max_m=2")
    )
    assert type(settings.fusion.settings["trunc_voxel_multiplier"]) is int
    fusion = registry.create("fusion", "tsdf", settings.fusion.settings, "fusion")
    assert type(fusion.trunc_voxel_multiplier) is float
    views, centre = sphere_views(radius_m=0.03, n_views=3)
    cloud = fusion.fuse(views)
    r = np.linalg.norm(cloud.points_world - centre, axis=1)
    assert abs(np.median(r) - 0.03) < 0.003


@pytest.mark.parametrize("name", FUSIONS)
def test_fusion_grid_budget_from_voxel_size_and_band(registry_pm, name):
    registry, _ = registry_pm
    factory = registry.factory("fusion", name, "fusion.name")
    with pytest.raises(ConfigError, match=r"^fusion\.voxel_size_m: 0\.0002 m .* GB\); expected at"):
        factory(voxel_size_m=0.0002)
    assert factory(voxel_size_m=0.0005).voxel_size_m == 0.0005  # within the budget
    with pytest.raises(ConfigError, match=r"^fusion\.k_variation: expected an integer in \[3, "):
        factory(k_variation=1)


def _beyond(view: RGBDView, depth_max_m: float) -> RGBDView:
    depth = np.where(view.mask, depth_max_m + 0.5, 0.0)
    return RGBDView(view.camera, view.rgb, depth, view.mask, view.depth_var_m2)


@pytest.mark.parametrize("name", FUSIONS)
def test_a_view_beyond_depth_max_is_skipped_and_all_beyond_named(registry_pm, name):
    """One masked view beyond ``depth_max_m`` crashed the TSDF ("No block is touched")."""
    registry, _ = registry_pm
    fusion = registry.create("fusion", name, {"depth_max_m": 1.0}, "fusion")
    views, centre = sphere_views(radius_m=0.03, n_views=4)
    mixed = [*views[:3], _beyond(views[3], 1.0)]
    cloud = fusion.fuse(mixed)
    assert abs(np.median(np.linalg.norm(cloud.points_world - centre, axis=1)) - 0.03) < 0.003
    with pytest.raises(InputError, match=r"depth_max_m=1"):
        fusion.fuse([_beyond(v, 1.0) for v in views])


# --------------------------------------------------------------------------------------------
# Tasks of a class
# --------------------------------------------------------------------------------------------


def test_taskgrasp_object_tasks_lists_each_class_tasks(registry_pm):
    _, pm = registry_pm
    assert class_tasks(pm, "screwdriver") == ("handover", "tool_use")
    assert set(class_tasks(pm, "cup")) == {"handover", "pour", "tool_use"}  # tool_use = pour
    assert pm.hook.taskgrasp_object_tasks(class_name="no_such_class") == []
    assert class_tasks(pm, "no_such_class") == ()


@pytest.mark.parametrize(
    "overrides,key",
    [
        (("task.name=nope",), "task.name"),
        (("task=pour",), "task.name"),
        (("task.also_judge=[handover,pour]",), r"task.also_judge\[1\]"),
    ],
)
def test_unknown_task_for_the_class_lists_its_tasks(compose, registry_pm, overrides, key):
    _, pm = registry_pm
    settings = unpack(compose(*overrides))
    with pytest.raises(ConfigError, match=rf"^{key}: .* class 'screwdriver'; its tasks: "):
        check_tasks(pm, "screwdriver", settings)
    with pytest.raises(ConfigError, match=r"none \(no plugin judges this class\)"):
        check_tasks(pm, "no_such_class", unpack(compose()))


def test_cup_tool_use_is_a_task(compose, registry_pm):
    _, pm = registry_pm
    check_tasks(pm, "cup", unpack(compose("object=cup", "task=tool_use")))  # no error


# --------------------------------------------------------------------------------------------
# Exit code 2 through the console script
# --------------------------------------------------------------------------------------------


def test_wrong_type_for_a_typed_key_exits_2_naming_it(capsys):
    assert unknown_key_problem(["seed=abc"]).startswith("seed: ")
    with pytest.raises(SystemExit) as info:
        main(["output.cloud_ply=abc"])
    assert info.value.code == EXIT_CONFIG_ERROR
    assert "output.cloud_ply: " in capsys.readouterr().err


def test_trial_refused_in_unpack_exits_2(compose, tmp_path, capsys):
    assert run_config(compose("seed=-1"), tmp_path / "run") == EXIT_CONFIG_ERROR
    assert "seed: expected an integer in [0, 4294967295], got -1" in capsys.readouterr().err


@pytest.mark.parametrize(
    "override,stage", [("task=pour", "object"), ("fusion.k_variation=1", "plugins")]
)
def test_trial_refused_while_building_exits_2(compose, tmp_path, capsys, override, stage):
    cfg = compose(override, "output.scene_png=false", "output.cloud_ply=false")
    assert run_config(cfg, tmp_path / "run") == EXIT_CONFIG_ERROR
    err = capsys.readouterr().err
    assert f"trial failed in {stage}: ConfigError: " in err


def test_dataclass_settings_are_checked_when_built_from_python():
    with pytest.raises(ConfigError, match=r"^execution\.hold_time_s: "):
        ExecutionProtocol(hold_time_s=-1.0)
    with pytest.raises(ConfigError, match=r"^layout\.tray_size_m\[0\]: "):
        SceneLayout(tray_size_m=(math.nan, 0.4))
    assert type(ExecutionProtocol(hold_time_s=5).hold_time_s) is float
