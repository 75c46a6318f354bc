# One SLURM job per run (hydra-submitit-launcher, `pip install r2r-toolkit[slurm]`).
# Override what your cluster needs, e.g. hydra.launcher.partition=gpu hydra.launcher.timeout_min=600.
defaults:
  - submitit_slurm

timeout_min: 480
cpus_per_task: 4
mem_gb: 16
nodes: 1
tasks_per_node: 1
array_parallelism: 9
