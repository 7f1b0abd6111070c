"""Hydra launchers that keep a sweep going when a worker dies.

The launchers of hydra-joblib-launcher, hydra-ray-launcher and hydra-submitit-launcher
return the jobs' results all at once: one worker killed by the kernel (out of memory) or a
signal makes ``TerminatedWorkerError`` (joblib), ``WorkerCrashedError`` (Ray) or
``FailedJobError`` / ``UncompletedJobError`` (submitit) end the whole sweep, and the other jobs'
results are thrown away with it. The launchers here are those launchers with that one thing
changed: a job whose worker dies is recorded as failed in stage ``worker`` (its state file and
its result.json, see :mod:`taskgrasp_core.sweep`) and the others go on. ``conf/hydra/launcher``
selects them under the names users know: ``hydra/launcher=joblib``, ``ray``, ``slurm`` and
``slurm_local`` (docs/sweeps.md).

joblib's process pool (loky) kills every worker when one dies, so the jobs running beside the
dead one die too, through no fault of theirs. After a break the launcher runs each job that was
running alone, in a pool of one worker process: a job that dies alone is the cause and is
recorded; the others, and the jobs never started, go back to the parallel pool. (joblib runs
``n_jobs=1`` in the launcher's own process, where a kill would end the sweep; this launcher
runs it in one worker process instead.)
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

from hydra.core.utils import JobReturn, JobStatus

from taskgrasp_core.sweep import read_job_state, record_dead_worker

log = logging.getLogger("taskgrasp")

EXIT_TRIAL_ERROR = 1  # taskgrasp_core.cli.EXIT_TRIAL_ERROR (not imported: cli imports Hydra apps)


def failed_return(overrides: Sequence[str], sweep_dir: Path, num: int, error: str) -> JobReturn:
    """Record job ``num`` as killed with its worker and return a JobReturn saying it failed.

    The status is COMPLETED with exit code 1, not FAILED: Hydra's sweeper re-raises a FAILED
    job's exception and would end the sweep; the summary reads the state files instead.
    """
    state = record_dead_worker(sweep_dir, num, overrides, error)
    log.error("job %d: its worker died: %s", num, error)
    ret = JobReturn()
    ret.overrides = list(overrides)
    ret.working_dir = str(state.get("run_dir") or sweep_dir)
    ret.task_name = "taskgrasp"
    ret.status = JobStatus.COMPLETED
    ret.return_value = EXIT_TRIAL_ERROR
    return ret


def finished_return(overrides: Sequence[str], sweep_dir: Path, num: int) -> JobReturn:
    """A JobReturn for a job whose result was lost with a broken pool but whose state file
    says it finished (its result.json is on disk)."""
    state = read_job_state(sweep_dir, num) or {}
    ret = JobReturn()
    ret.overrides = list(overrides)
    ret.working_dir = str(state.get("run_dir") or sweep_dir)
    ret.task_name = "taskgrasp"
    ret.status = JobStatus.COMPLETED
    ret.return_value = int(state.get("exit_code") or 0)
    return ret


def _exit_codes(exc: BaseException) -> str:
    """The workers' exit codes loky names in a TerminatedWorkerError (``{SIGKILL(-9)}``)."""
    text = " ".join(str(exc).split())
    codes = text.rpartition("exit codes of the workers are")[2].split("Detailed")[0].strip()
    return codes or "unknown"


def _finished(sweep_dir: Path, num: int) -> bool:
    state = read_job_state(sweep_dir, num)
    return state is not None and state.get("state") in ("done", "skipped", "failed")


def _started(sweep_dir: Path, num: int, since: float) -> bool:
    state = read_job_state(sweep_dir, num)
    return state is not None and float(state.get("updated", 0.0)) >= since


def gather(
    getters: Sequence[Callable[[], JobReturn]],
    job_overrides: Sequence[Sequence[str]],
    initial_job_idx: int,
    sweep_dir: Path,
    errors: tuple[type[BaseException], ...],
) -> list[JobReturn]:
    """Each job's JobReturn from its getter; a getter raising one of ``errors`` (the worker
    died) records that job as failed and the others are still collected."""
    out = []
    for i, (get, overrides) in enumerate(zip(getters, job_overrides, strict=True)):
        try:
            out.append(get())
        except errors as exc:
            first = str(exc).strip().splitlines()
            error = f"{type(exc).__name__}: {first[0] if first else ''}"
            out.append(failed_return(overrides, sweep_dir, initial_job_idx + i, error))
    return out


# ---------------------------------------------------------------------------------------------
# joblib
# ---------------------------------------------------------------------------------------------

# conf/hydra/launcher/joblib.yaml and ray.yaml take the plugins' own config names on purpose;
# Hydra checks them against those schemas and warns about it in every process that composes.
SCHEMA_MATCH_WARNING = r"(?s).*hydra/launcher/.* is validated against ConfigStore schema"


def execute_job(*args: Any) -> JobReturn:
    """hydra-joblib-launcher's ``execute_job`` in a worker, without the schema-match warning."""
    import warnings

    from hydra_plugins.hydra_joblib_launcher._core import execute_job as upstream

    warnings.filterwarnings("ignore", message=SCHEMA_MATCH_WARNING)
    return upstream(*args)


try:
    from hydra_plugins.hydra_joblib_launcher.joblib_launcher import (
        JoblibLauncher as _JoblibLauncher,
    )
except ImportError:  # pragma: no cover - hydra-joblib-launcher is a dependency
    _JoblibLauncher = object


class JoblibLauncher(_JoblibLauncher):
    """hydra-joblib-launcher's launcher; a worker that dies fails its job, not the sweep."""

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        """Run the jobs in joblib's process pool, again and again after a break, each job that
        was running at a break alone, until every job has finished or was recorded failed."""
        import time

        from hydra.core.singleton import Singleton
        from hydra.core.utils import configure_log, filter_overrides, setup_globals
        from hydra_plugins.hydra_joblib_launcher._core import process_joblib_cfg
        from joblib import Parallel, delayed, effective_n_jobs
        from joblib.externals.loky import get_reusable_executor
        from joblib.externals.loky.process_executor import TerminatedWorkerError

        setup_globals()
        assert self.config is not None and self.task_function is not None
        assert self.hydra_context is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        joblib_cfg = dict(self.joblib)
        joblib_cfg["backend"] = "loky"  # as upstream: the threading backend breaks Hydra
        process_joblib_cfg(joblib_cfg)
        log.info(
            "Joblib.Parallel(%s) is launching %d jobs; sweep output dir: %s",
            ",".join(f"{k}={v}" for k, v in joblib_cfg.items()),
            len(job_overrides),
            sweep_dir,
        )
        for i, overrides in enumerate(job_overrides):
            log.info("\t#%d : %s", initial_job_idx + i, " ".join(filter_overrides(overrides)))
        singleton_state = Singleton.get_state()
        results: dict[int, JobReturn] = {}

        def args(i: int) -> tuple[Any, ...]:
            return (
                initial_job_idx + i,
                job_overrides[i],
                self.hydra_context,
                self.config,
                self.task_function,
                singleton_state,
            )

        def alone(i: int) -> None:
            # joblib runs n_jobs=1 in this very process, where a kill would end the sweep:
            # a pool of one worker process keeps the launcher out of harm's way.
            num = initial_job_idx + i
            try:
                future = get_reusable_executor(max_workers=1).submit(execute_job, *args(i))
                results[i] = future.result()
            except TerminatedWorkerError as exc:
                why = f"the worker running the trial died (exit code {_exit_codes(exc)})"
                results[i] = failed_return(job_overrides[i], sweep_dir, num, why)

        pending = list(range(len(job_overrides)))
        if effective_n_jobs(joblib_cfg.get("n_jobs")) == 1:
            for i in pending:
                alone(i)
            pending = []
        while pending:
            batch, pending = pending, []
            since = time.time()
            try:
                runs = Parallel(**joblib_cfg)(delayed(execute_job)(*args(i)) for i in batch)
                results.update(zip(batch, runs, strict=True))
            except TerminatedWorkerError as exc:
                running = []
                for i in batch:
                    num = initial_job_idx + i
                    if _finished(sweep_dir, num):
                        results[i] = finished_return(job_overrides[i], sweep_dir, num)
                    elif _started(sweep_dir, num, since):
                        running.append(i)
                    else:
                        pending.append(i)
                log.warning(
                    "a joblib worker died (exit codes %s); the %d jobs that were running rerun "
                    "one at a time (a job whose worker dies alone is recorded as failed), then "
                    "the %d not started go back to the pool",
                    _exit_codes(exc),
                    len(running),
                    len(pending),
                )
                for i in running:
                    alone(i)
        return [results[i] for i in range(len(job_overrides))]


# ---------------------------------------------------------------------------------------------
# Ray
# ---------------------------------------------------------------------------------------------


def _ray_launcher_base() -> Any:
    try:
        from hydra_plugins.hydra_ray_launcher.ray_launcher import RayLauncher as Base
    except ImportError:  # the extra taskgrasp[ray] is not installed
        return None
    return Base


_RayBase = _ray_launcher_base()


class RayLauncher(_RayBase or object):  # type: ignore[misc]
    """hydra-ray-launcher's local-or-cluster launcher (``hydra/launcher=ray``); a job whose
    Ray worker dies (``WorkerCrashedError``, ``RayTaskError``) fails, the others go on."""

    def __init__(self, ray: Any) -> None:
        if _RayBase is None:
            from taskgrasp_core.errors import ConfigError

            raise ConfigError(
                "hydra/launcher=ray: hydra-ray-launcher is not installed; "
                "pip install 'taskgrasp[ray]'"
            )
        super().__init__(ray=ray)

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        """Submit every job to Ray, then collect the results one by one."""
        import ray
        from hydra.core.singleton import Singleton
        from hydra.core.utils import configure_log, filter_overrides, setup_globals
        from hydra_plugins.hydra_ray_launcher._launcher_util import launch_job_on_ray, start_ray
        from omegaconf import open_dict

        setup_globals()
        assert self.config is not None and self.hydra_context is not None
        assert self.task_function is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        log.info("Ray launcher: %d jobs, sweep output dir: %s", len(job_overrides), sweep_dir)
        # As upstream: too little object-store memory fails in small machines (ray#11966).
        with open_dict(self.ray_cfg):
            self.ray_cfg.init.setdefault("object_store_memory", 78643200)
        start_ray(self.ray_cfg.init)
        refs = []
        for i, overrides in enumerate(job_overrides):
            num = initial_job_idx + i
            log.info("\t#%d : %s", num, " ".join(filter_overrides(overrides)))
            sweep_config = self.hydra_context.config_loader.load_sweep_config(
                self.config, list(overrides)
            )
            with open_dict(sweep_config):
                sweep_config.hydra.job.id = f"job_id_for_{num}"
                sweep_config.hydra.job.num = num
            refs.append(
                launch_job_on_ray(
                    self.hydra_context,
                    self.ray_cfg.remote,
                    sweep_config,
                    self.task_function,
                    Singleton.get_state(),
                )
            )
        getters: list[Callable[[], JobReturn]] = [functools.partial(_ray_result, r) for r in refs]
        return gather(
            getters, job_overrides, initial_job_idx, sweep_dir, (ray.exceptions.RayError,)
        )


# ---------------------------------------------------------------------------------------------
# submitit (SLURM, and its local executor)
# ---------------------------------------------------------------------------------------------


def _submitit_bases() -> tuple[Any, Any]:
    try:
        from hydra_plugins.hydra_submitit_launcher.submitit_launcher import (
            LocalLauncher,
            SlurmLauncher,
        )
    except ImportError:  # the extra taskgrasp[slurm] is not installed
        return None, None
    return LocalLauncher, SlurmLauncher


_SubmititLocal, _SubmititSlurm = _submitit_bases()


class _SubmititGather:
    """submitit's launch with the results gathered job by job (a failed job fails alone)."""

    _EXECUTOR = "abstract"
    params: dict[str, Any]
    config: Any

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        """As hydra-submitit-launcher's launch, but a job that died is recorded, not raised."""
        import os

        import submitit
        from hydra.core.singleton import Singleton
        from hydra.core.utils import filter_overrides
        from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
        from omegaconf import OmegaConf

        assert self.config is not None and len(job_overrides) > 0
        init_keys = {"max_num_timeout"}
        init_params = {"folder": self.params["submitit_folder"]}
        init_params.update(
            {f"{self._EXECUTOR}_{k}": v for k, v in self.params.items() if k in init_keys}
        )
        executor = submitit.AutoExecutor(cluster=self._EXECUTOR, **init_params)
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(
            **{
                k if k in base else f"{self._EXECUTOR}_{k}": v
                for k, v in self.params.items()
                if k not in init_keys | {"submitit_folder"}
            }
        )
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        if "mode" in self.config.hydra.sweep:
            os.chmod(sweep_dir, mode=int(str(self.config.hydra.sweep.mode), 8))
        log.info("submitit %r: %d jobs, sweep output dir: %s", self._EXECUTOR, len(job_overrides),
                 sweep_dir)  # fmt: skip
        params = []
        for i, overrides in enumerate(job_overrides):
            num = initial_job_idx + i
            log.info("\t#%d : %s", num, " ".join(filter_overrides(overrides)))
            params.append(
                (list(overrides), "hydra.sweep.dir", num, f"job_id_for_{num}",
                 Singleton.get_state())
            )  # fmt: skip
        # submitit calls this launcher (pickled) once per job; its stubs want a function.
        run: Callable[..., Any] = cast(Callable[..., Any], self)
        jobs: list[Any] = executor.map_array(run, *zip(*params, strict=True))
        getters: list[Callable[[], JobReturn]] = [functools.partial(_first_result, j) for j in jobs]
        errors = (submitit.core.utils.FailedJobError, submitit.core.utils.UncompletedJobError)
        return gather(getters, job_overrides, initial_job_idx, sweep_dir, errors)


def _ray_result(ref: Any) -> JobReturn:
    """The JobReturn a Ray task returned (waits for it)."""
    import ray

    result: JobReturn = ray.get(ref)
    return result


def _first_result(job: Any) -> JobReturn:
    """The JobReturn of a finished submitit job (each job runs one trial)."""
    result: JobReturn = job.results()[0]
    return result


def _need_submitit() -> None:
    if _SubmititLocal is None:
        from taskgrasp_core.errors import ConfigError

        raise ConfigError(
            "hydra/launcher=slurm: hydra-submitit-launcher is not installed; "
            "pip install 'taskgrasp[slurm]'"
        )


class SlurmLauncher(_SubmititGather, _SubmititSlurm or object):  # type: ignore[misc]
    """hydra-submitit-launcher's SLURM launcher (``hydra/launcher=slurm``), one failed job
    at a time."""

    _EXECUTOR = "slurm"

    def __init__(self, **params: Any) -> None:
        _need_submitit()
        super().__init__(**params)


class SlurmLocalLauncher(_SubmititGather, _SubmititLocal or object):  # type: ignore[misc]
    """The same launcher on submitit's local executor (``hydra/launcher=slurm_local``): each
    job a process on this machine, for trying a SLURM sweep without a cluster."""

    _EXECUTOR = "local"

    def __init__(self, **params: Any) -> None:
        _need_submitit()
        super().__init__(**params)
