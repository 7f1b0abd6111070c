# hydra/launcher=slurm: one SLURM array job per sweep through hydra-submitit-launcher
# (pip install 'taskgrasp[slurm]'); a job that fails or dies is recorded as failed and the
# others' results are kept. Every key is hydra-submitit-launcher's (SlurmQueueConf); set the
# partition (and account) of your cluster, e.g. hydra.launcher.partition=cpu. docs/sweeps.md
_target_: hydra_plugins.taskgrasp_launchers.launchers.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 30  # one trial takes about 20-40 s on one core; 30 min is a generous bound
cpus_per_task: 1  # a trial uses one core (MuJoCo, Open3D and numpy on one thread)
gpus_per_node: null
tasks_per_node: 1
mem_gb: 4  # a trial peaks under 2 GB
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
partition: null
qos: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
account: null
signal_delay_s: 120
max_num_timeout: 0
additional_parameters: {}
array_parallelism: 256
setup:
  - export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 MUJOCO_GL=egl
