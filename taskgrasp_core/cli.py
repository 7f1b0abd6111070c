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
import time
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from taskgrasp_core import sweep
from taskgrasp_core.config import register_schemas, unpack, with_default_selection
from taskgrasp_core.errors import TaskGraspError
from taskgrasp_core.plugins import PROVIDER_HOOKS, build_registry, discover
from taskgrasp_core.sweep import record_failure, resumable_result, write_job_state

log = logging.getLogger("taskgrasp")
CONFIG_MODULE = "taskgrasp_conf"
# Exit codes (docs/sweeps.md): a failed trial or a sweep with any failed or missing job exits 1,
# a configuration error (ours or Hydra's) 2, an interrupted run 130 (128 + SIGINT).
EXIT_TRIAL_ERROR = 1
EXIT_CONFIG_ERROR = 2
EXIT_INTERRUPTED = 130


def _stamp(path: Path) -> tuple[int, int] | None:
    """(inode, mtime) of a file, None when absent: a rename-written file always gets a new
    inode, so a changed stamp means the file was written."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns


def _plain_config(cfg: DictConfig) -> dict[str, Any]:
    try:
        data = OmegaConf.to_container(cfg, resolve=True)
    except Exception:  # an interpolation that does not resolve: keep it as written
        data = OmegaConf.to_container(cfg, resolve=False)
    return {str(k): v for k, v in data.items()} if isinstance(data, dict) else {}


def run_config(cfg: DictConfig, run_dir: Path) -> int:
    """Run the trial described by a composed config; returns the process exit code.

    0: the trial ran and every output was written. 1: the trial failed, or an output (first of
    all result.json) could not be written. 2: a configuration error. A failure is written to
    result.json (``status: error`` with its stage) whenever the disk takes it.
    """
    from taskgrasp_core.pipeline import run_trial, summary

    try:
        settings = unpack(cfg)
        pm, infos = discover()
        registry = build_registry(pm, infos)
    except TaskGraspError as exc:
        log.error("%s", exc)
        print(f"taskgrasp: error: {exc}", file=sys.stderr)
        record_failure(run_dir, _plain_config(cfg), "config", f"{type(exc).__name__}: {exc}")
        return EXIT_CONFIG_ERROR
    before = _stamp(run_dir / "result.json")
    record = run_trial(settings, registry, pm, run_dir)
    written = _stamp(run_dir / "result.json") not in (None, before)
    print(json.dumps({"run_dir": str(run_dir), **summary(record), "result_written": written}))
    code = 0
    if record.status == "error":
        print(f"taskgrasp: trial failed in {record.error_stage}: {record.error}", file=sys.stderr)
        # A configuration mistake found while building the trial is the user's to fix.
        code = EXIT_CONFIG_ERROR if record.config_error else EXIT_TRIAL_ERROR
    for name, error in record.observer_failures.items():
        print(f"taskgrasp: error: observer {name} failed: {error}", file=sys.stderr)
    if not written:
        print(
            f"taskgrasp: error: the trial's result could not be written to "
            f"{run_dir / 'result.json'}; its result is lost (status was {record.status})",
            file=sys.stderr,
        )
    if (record.observer_failures or not written) and code == 0:
        code = EXIT_TRIAL_ERROR
    return code


def _resumed(cfg: DictConfig, run_dir: Path) -> int | None:
    """With ``resume=true``: the exit code of a kept result (None: run the trial)."""
    if not cfg.get("resume"):
        return None
    result, why = resumable_result(run_dir, _plain_config(cfg))
    if result is None:
        log.info("resume: running %s (%s)", run_dir, why)
        return None
    status = result.get("status")
    print(json.dumps({"run_dir": str(run_dir), "status": status, "skipped": "resume"}))
    return EXIT_TRIAL_ERROR if status == "error" else 0


def _job_outcome(
    run_dir: Path, code: int, skipped: bool, written: bool
) -> tuple[str, dict[str, Any]]:
    """A finished job's state and the fields its state file records, from its result.json
    (``written``: this job wrote it, or resume kept it)."""
    result = None
    if written:
        try:
            result = json.loads((run_dir / "result.json").read_text())
        except (OSError, ValueError):
            result = None
    if not isinstance(result, dict):
        return "failed", {
            "status": "error",
            "error_stage": "output",
            "error": "the trial's result.json could not be written",
            "exit_code": code,
        }
    fields = {
        "status": result.get("status"),
        "error_stage": result.get("error_stage"),
        "error": result.get("error"),
        "exit_code": code,
    }
    return ("skipped" if skipped else "done"), fields


def _job_state(sweep_dir: Path, num: int, state: str, **fields: Any) -> None:
    """Write a job's state file; a failure (a full disk) is logged, never raised: the state
    files feed the progress bar, the trial's own record is its result.json."""
    try:
        write_job_state(sweep_dir, num, state, **fields)
    except OSError as exc:
        log.error("job %d: could not write its state file: %s", num, exc)


def run_job(cfg: DictConfig, run_dir: Path, sweep_dir: Path | None, num: int | None) -> int:
    """One Hydra job: resume or run the trial, and in a sweep keep its state file up to date.

    Nothing raised by a trial escapes: in a sweep, one failed trial must not stop the others.
    """
    overrides: list[str] = []
    started = time.time()
    if sweep_dir is not None and num is not None:
        from hydra.core.hydra_config import HydraConfig

        overrides = list(HydraConfig.get().overrides.task)
        _job_state(
            sweep_dir, num, "running", overrides=overrides, run_dir=str(run_dir), started=started
        )
    skipped = False
    before = _stamp(run_dir / "result.json")
    try:
        code = _resumed(cfg, run_dir)
        skipped = code is not None
        if code is None:
            code = run_config(cfg, run_dir)
    except Exception as exc:  # outside the trial's stages: record it as the job's failure
        log.error("job failed:\n%s", traceback.format_exc())
        print(f"taskgrasp: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        record_failure(run_dir, _plain_config(cfg), "job", f"{type(exc).__name__}: {exc}")
        code = EXIT_TRIAL_ERROR
    if sweep_dir is not None and num is not None:
        written = skipped or _stamp(run_dir / "result.json") not in (None, before)
        state, fields = _job_outcome(run_dir, code, skipped, written)
        _job_state(
            sweep_dir,
            num,
            state,
            overrides=overrides,
            run_dir=str(run_dir),
            started=started,
            **fields,
        )
    return code


def register_launchers() -> None:
    """Register taskgrasp's launchers with Hydra (``hydra/launcher=joblib|ray|slurm|...``).

    Hydra finds plugins by walking the ``hydra_plugins`` namespace on disk, which misses a
    package installed in editable mode; registering by hand works for every install.
    """
    from hydra.core.plugins import Plugins
    from hydra.plugins.plugin import Plugin

    from hydra_plugins.taskgrasp_launchers import launchers

    for cls in (
        launchers.JoblibLauncher,
        launchers.RayLauncher,
        launchers.SlurmLauncher,
        launchers.SlurmLocalLauncher,
    ):
        # Without its optional extra ([ray], [slurm]) a launcher has no Hydra base class:
        # it is left out, and choosing it says which extra to install.
        if isinstance(cls, type) and issubclass(cls, Plugin):
            Plugins.instance().register(cls)


def _hydra_entry() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    from hydra_plugins.taskgrasp_launchers import launchers

    register_schemas()
    register_launchers()
    # conf/hydra/launcher/{joblib,ray}.yaml take the names of the plugins' own configs on
    # purpose (docs/sweeps.md), so Hydra checks them against those schemas, and says so.
    warnings.filterwarnings("ignore", message=launchers.SCHEMA_MATCH_WARNING)

    @hydra.main(config_path=f"pkg://{CONFIG_MODULE}", config_name="config", version_base="1.3")
    def app(cfg: DictConfig) -> int:
        hc = HydraConfig.get()
        run_dir = Path(hc.runtime.output_dir)
        multirun = hc.mode is not None and hc.mode.name == "MULTIRUN"
        if multirun:
            code = run_job(cfg, run_dir, Path(str(hc.sweep.dir)), int(hc.job.num))
            return code  # the sweep goes on; its summary gives the exit code
        code = run_job(cfg, run_dir, None, None)
        if code:
            sys.exit(code)
        return code

    app()


def _is_config_error(exc: BaseException | None) -> bool:
    """Whether Hydra stopped on a configuration problem (composition, overrides, schema)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    return isinstance(exc, HydraException | OmegaConfBaseException)


def main(argv: Sequence[str] | None = None) -> None:
    """``taskgrasp [overrides...]``: run one trial, or a sweep with ``-m``.

    Exit codes: 0 every trial ran and was written (or kept by ``resume=true``); 1 a trial (or
    any job of a sweep) failed or lost its result; 2 a configuration error, Hydra's included;
    130 interrupted (finished trials are kept: rerun with ``resume=true``).
    """
    args = _with_selection(list(sys.argv[1:] if argv is None else argv))
    if any(a.split("=", 1)[0] == "--experimental-rerun" for a in args):
        print(
            "taskgrasp: error: --experimental-rerun is turned off: it unpickles "
            ".hydra/config.pickle, and unpickling a file can run any code in it. Rerun a "
            "trial from its overrides instead: taskgrasp $(cat <run dir>/.hydra/overrides.yaml "
            "| sed 's/^- //') hydra.run.dir=<run dir>",
            file=sys.stderr,
        )
        sys.exit(EXIT_CONFIG_ERROR)
    problem = unknown_key_problem(args)
    if problem:
        print(f"taskgrasp: error: {problem}", file=sys.stderr)
        sys.exit(EXIT_CONFIG_ERROR)
    sys.argv = [sys.argv[0] if sys.argv else "taskgrasp", *args]
    sweep.LAST = None
    try:
        _hydra_entry()
    except SystemExit as exc:
        counts = sweep.finish_sweep()  # a launcher that gave up: still say what was done
        if exc.code == 1 and _is_config_error(exc.__context__):
            sys.exit(EXIT_CONFIG_ERROR)
        if counts is not None and not exc.code:
            sys.exit(sweep.sweep_exit_code(counts))
        raise
    except KeyboardInterrupt:
        sweep.finish_sweep()
        print(
            "taskgrasp: interrupted; every finished trial is kept: rerun the same command "
            "with resume=true to run only the rest",
            file=sys.stderr,
        )
        sys.exit(EXIT_INTERRUPTED)
    except Exception as exc:  # HYDRA_FULL_ERROR=1 lets Hydra's own exceptions through
        sweep.finish_sweep()
        if _is_config_error(exc):
            traceback.print_exc()
            sys.exit(EXIT_CONFIG_ERROR)
        raise
    if sweep.LAST is not None:
        sys.exit(sweep.sweep_exit_code(sweep.LAST))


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
