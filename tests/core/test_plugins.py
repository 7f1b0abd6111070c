"""Plugin discovery through the entry-point group, blocking, broken plugins, duplicates."""

from __future__ import annotations

import types
from importlib import metadata

import pytest

from taskgrasp_core import hookimpl, plugins
from taskgrasp_core.cli import plugins_main
from taskgrasp_core.errors import ConfigError, PluginError
from taskgrasp_core.plugins import build_registry, check_settings, discover

BUILTINS = {
    "constraints_criteria",
    "fusion_tsdf",
    "grippers_panda",
    "grippers_sampling",
    "keypoints_oracle",
    "objects_library",
    "observers_outputs",
    "simulators_mujoco",
    "simulators_pybullet",
}


def test_builtins_are_discovered_through_entry_points():
    pm, infos = discover()
    loaded = {i.name for i in infos if i.status == "loaded"}
    assert loaded >= BUILTINS
    registry = build_registry(pm, infos)
    assert "mujoco" in registry.names("simulators") and "pybullet" in registry.names("simulators")
    assert registry.owners["fusion"]["tsdf"] == "fusion_tsdf"


def test_block_env_var_keeps_a_plugin_out(monkeypatch):
    monkeypatch.setenv(plugins.BLOCK_ENV, "fusion_tsdf, keypoints_oracle")
    pm, infos = discover()
    status = {i.name: i.status for i in infos}
    assert status["fusion_tsdf"] == "blocked" and status["keypoints_oracle"] == "blocked"
    registry = build_registry(pm, infos)
    assert "tsdf" not in registry.names("fusion")
    assert "panda" in registry.names("grippers")


def _with_broken_entry_point(monkeypatch):
    real = plugins._entry_points()
    broken = metadata.EntryPoint(
        name="broken_plugin", value="taskgrasp_no_such_module_xyz", group=plugins.ENTRY_POINT_GROUP
    )
    monkeypatch.setattr(plugins, "_entry_points", lambda: [*real, broken])


def test_broken_plugin_is_reported_by_name(monkeypatch, capsys):
    _with_broken_entry_point(monkeypatch)
    pm, infos = discover()
    info = next(i for i in infos if i.name == "broken_plugin")
    assert info.status == "failed" and "ModuleNotFoundError" in info.error
    with pytest.raises(PluginError, match=r"plugin 'broken_plugin'.*TASKGRASP_BLOCK_PLUGINS"):
        build_registry(pm, infos)
    # The listing command shows it, with a failing exit code, instead of crashing.
    assert plugins_main() == 1
    out = capsys.readouterr().out
    assert "broken_plugin  [failed]" in out and "fusion_tsdf  [loaded]" in out


def test_broken_plugin_can_be_blocked(monkeypatch):
    _with_broken_entry_point(monkeypatch)
    monkeypatch.setenv(plugins.BLOCK_ENV, "broken_plugin")
    pm, infos = discover()
    build_registry(pm, infos)  # no error


def test_duplicate_provider_name_is_an_error():
    dup = types.ModuleType("dup")

    @hookimpl
    def taskgrasp_register_fusion():
        return {"tsdf": object}

    dup.taskgrasp_register_fusion = taskgrasp_register_fusion
    pm, infos = discover(extra=[("dup_plugin", dup)])
    with pytest.raises(PluginError, match="'tsdf' registered twice"):
        build_registry(pm, infos)


def test_hook_without_spec_is_rejected():
    bad = types.ModuleType("bad")

    @hookimpl
    def taskgrasp_register_fusoin():  # typo: no such hook
        return {}

    bad.taskgrasp_register_fusoin = taskgrasp_register_fusoin
    with pytest.raises(PluginError, match="no spec"):
        discover(extra=[("bad_plugin", bad)])


def test_registration_must_return_a_mapping():
    bad = types.ModuleType("bad")

    @hookimpl
    def taskgrasp_register_grippers():
        return ["panda2"]

    bad.taskgrasp_register_grippers = taskgrasp_register_grippers
    pm, infos = discover(extra=[("bad_plugin", bad)])
    with pytest.raises(PluginError, match="must return a mapping"):
        build_registry(pm, infos)


def test_check_settings_types():
    def factory(*, a: float = 1.0, b: int = 2, c: list[float] | None = None) -> None: ...

    checked = check_settings(factory, {"a": 3, "b": 4}, "x")
    assert checked == {"a": 3.0, "b": 4} and type(checked["a"]) is float  # int -> float
    with pytest.raises(ConfigError, match=r"x\.b: expected an integer, got 1\.5"):
        check_settings(factory, {"b": 1.5}, "x")
    with pytest.raises(
        ConfigError, match=r"x\.d: unknown setting; valid settings: \['a', 'b', 'c'\]"
    ):
        check_settings(factory, {"d": 1}, "x")
    with pytest.raises(ConfigError, match=r"x\.a: expected a finite number, got True"):
        check_settings(factory, {"a": True}, "x")
    with pytest.raises(ConfigError, match=r"x\.a: expected a finite number, got nan"):
        check_settings(factory, {"a": float("nan")}, "x")
    with pytest.raises(ConfigError, match=r"x\.c\[1\]: expected a finite number, got 'z'"):
        check_settings(factory, {"c": [1.0, "z"]}, "x")


def test_plugins_command_lists_hooks_and_sources(capsys):
    assert plugins_main() == 0
    out = capsys.readouterr().out
    assert "simulators_mujoco  [loaded]  taskgrasp_plugins.simulators.mujoco_panda" in out
    assert "hooks: taskgrasp_register_simulators" in out
    assert "simulators: mujoco" in out
    assert "(from taskgrasp)" in out
