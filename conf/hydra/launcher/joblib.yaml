# hydra/launcher=joblib: hydra-joblib-launcher's launcher and settings, taskgrasp's way: a job
# whose worker dies (killed, out of memory) is recorded as failed in stage "worker" and the
# sweep goes on (hydra-joblib-launcher's own ends the sweep with TerminatedWorkerError).
# This file shadows the plugin's config of the same name. docs/sweeps.md
_target_: hydra_plugins.taskgrasp_launchers.launchers.JoblibLauncher
n_jobs: -1  # concurrent jobs; -1: one per CPU
backend: null
prefer: processes
require: null
verbose: 0
timeout: null
pre_dispatch: 2*n_jobs
batch_size: auto
temp_folder: null
max_nbytes: null
mmap_mode: r
