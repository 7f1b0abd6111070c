"""Console scripts: ``taskgrasp`` (a Hydra app running trials) and ``taskgrasp-plugins``.

``taskgrasp +gripper=panda +sim=mujoco task=handover`` and a bare ``taskgrasp`` run the same
default trial: the gripper and simulator groups cannot sit in the defaults list and still be
chosen with ``+group=...``, so :func:`main` appends the default selection when the command
line makes none (:func:`taskgrasp_core.config.with_default_selection`).
"""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from taskgrasp_core.config import register_schemas, unpack, with_default_selection
from taskgrasp_core.errors import TaskGraspError
from taskgrasp_core.plugins import PROVIDER_HOOKS, build_registry, discover

log = logging.getLogger("taskgrasp")
CONFIG_MODULE = "taskgrasp_conf"
EXIT_TRIAL_ERROR = 1
EXIT_CONFIG_ERROR = 2


def run_config(cfg: DictConfig, run_dir: Path) -> int:
    """Run the trial described by a composed config; returns the process exit code."""
    from taskgrasp_core.pipeline import run_trial, summary

    try:
        settings = unpack(cfg)
        pm, infos = discover()
        registry = build_registry(pm, infos)
    except TaskGraspError as exc:
        log.error("%s", exc)
        print(f"taskgrasp: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    record = run_trial(settings, registry, pm, run_dir)
    print(json.dumps({"run_dir": str(run_dir), **summary(record)}))
    if record.status == "error":
        print(f"taskgrasp: trial failed in {record.error_stage}: {record.error}", file=sys.stderr)
        # A configuration mistake found while building the trial is the user's to fix.
        return EXIT_CONFIG_ERROR if record.config_error else EXIT_TRIAL_ERROR
    return 0


def _hydra_entry() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    register_schemas()

    @hydra.main(config_path=f"pkg://{CONFIG_MODULE}", config_name="config", version_base="1.3")
    def app(cfg: DictConfig) -> int:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        code = run_config(cfg, run_dir)
        # In a sweep, one failed trial must not stop the others: record it and go on.
        mode = HydraConfig.get().mode
        if mode is not None and mode.name == "MULTIRUN":
            return code
        if code:
            sys.exit(code)
        return code

    app()


def main(argv: Sequence[str] | None = None) -> None:
    """``taskgrasp [overrides...]``: run one trial, or a sweep with ``-m``."""
    args = _with_selection(list(sys.argv[1:] if argv is None else argv))
    problem = unknown_key_problem(args)
    if problem:
        print(f"taskgrasp: error: {problem}", file=sys.stderr)
        sys.exit(EXIT_CONFIG_ERROR)
    sys.argv = [sys.argv[0] if sys.argv else "taskgrasp", *args]
    _hydra_entry()


def unknown_key_problem(args: Sequence[str]) -> str | None:
    """For an override naming a key the schema lacks, a message listing the valid keys; for a
    value of the wrong type for a typed key, a message naming the key.

    Hydra names the unknown key but not the valid ones. Sweeps and Hydra flags are left to
    Hydra (their values are not single overrides); any other composition error is Hydra's to
    report too.
    """
    if any(a.startswith("-") for a in args):
        return None
    from hydra import compose, initialize_config_module
    from hydra.errors import ConfigCompositionException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, ValidationError

    register_schemas()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        try:
            compose(config_name="config", overrides=list(args))
            return None
        except ConfigCompositionException as exc:
            cause = exc.__cause__
            if isinstance(cause, ValidationError) and getattr(cause, "full_key", None):
                # A value of the wrong type for a typed key: a config error (exit 2), not
                # Hydra's exit 1 that reads like a failed trial.
                return f"{cause.full_key}: {str(cause.msg).splitlines()[0]}"
            unknown = isinstance(cause, ConfigKeyError | ConfigAttributeError)
            if not unknown or not getattr(cause, "full_key", None):
                return None
            full_key = str(getattr(cause, "full_key", ""))
            parent = full_key.rpartition(".")[0]
            good = [a for a in args if not a.lstrip("+~").startswith(full_key)]
            base = compose(config_name="config", overrides=good)
            node = OmegaConf.select(base, parent) if parent else base
            valid = sorted(str(k) for k in node) if isinstance(node, DictConfig) else []
            return f"{full_key}: unknown key; valid keys: {valid}"
        except Exception:  # syntax errors and the like: Hydra's own report says it best
            return None


# Hydra flags that take a value in the next argument.
_VALUE_FLAGS = {
    "--config-name",
    "-cn",
    "--config-path",
    "-cp",
    "--config-dir",
    "-cd",
    "--experimental-rerun",
    "--package",
    "-p",
    "--cfg",
    "-c",
}


def _with_selection(args: list[str]) -> list[str]:
    flags: list[str] = []
    overrides: list[str] = []
    take_value = False
    for a in args:
        if take_value:
            flags.append(a)
            take_value = False
        elif a.startswith("-"):
            flags.append(a)
            take_value = a in _VALUE_FLAGS
        else:
            overrides.append(a)
    return flags + with_default_selection(overrides)


def plugins_main(argv: Sequence[str] | None = None) -> int:
    """``taskgrasp-plugins``: list every plugin, its hooks, what it registers and its source."""
    pm, infos = discover()
    try:
        registry = build_registry(pm, infos, strict=False)
    except TaskGraspError as exc:
        print(f"taskgrasp-plugins: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    lines = []
    for info in infos:
        lines.append(f"{info.name}  [{info.status}]  {info.module}  (from {info.distribution})")
        if info.status == "failed":
            lines.append(f"    error: {info.error}")
            continue
        if info.status == "blocked":
            continue
        plugin = pm.get_plugin(info.name)
        hooks = sorted(h.name for h in pm.get_hookcallers(plugin) or [])
        lines.append(f"    hooks: {', '.join(hooks)}")
        for kind in PROVIDER_HOOKS:
            names = [n for n, owner in registry.owners.get(kind, {}).items() if owner == info.name]
            if names:
                lines.append(f"    {kind}: {', '.join(sorted(names))}")
    print("\n".join(lines))
    return 0 if all(i.status != "failed" for i in infos) else 1
