# hydra/launcher=slurm_local: the SLURM launcher on submitit's local executor, each job a
# process on this machine: try a SLURM sweep (its folders, its failure handling) without a
# cluster (pip install 'taskgrasp[slurm]'). docs/sweeps.md
_target_: hydra_plugins.taskgrasp_launchers.launchers.SlurmLocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 30
cpus_per_task: 1
gpus_per_node: null
tasks_per_node: 1
mem_gb: null
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
