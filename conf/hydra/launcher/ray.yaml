# hydra/launcher=ray: hydra-ray-launcher's launcher (pip install 'taskgrasp[ray]'), taskgrasp's
# way: a job whose Ray worker dies is recorded as failed in stage "worker" and the sweep goes
# on. init: the arguments of ray.init (address null starts a local Ray instance; "auto" joins
# a running cluster); remote: of ray.remote for each job. This file shadows the plugin's config
# of the same name. docs/sweeps.md
_target_: hydra_plugins.taskgrasp_launchers.launchers.RayLauncher
ray:
  init:
    address: null
    num_cpus: null  # null: every CPU of this machine
    include_dashboard: false
  remote:
    num_cpus: 1
    max_retries: 0  # a dead worker's job is recorded failed; resume=true reruns it
