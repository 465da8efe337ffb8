# A SLURM cluster through submitit: ipr-exp -m hydra/launcher=slurm hydra.launcher.partition=...
# Paper-scale jobs want a GPU each; rendering shards want CPUs (sim.num_shards / sim.shard).
defaults:
  - submitit_slurm

timeout_min: 360
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 48
nodes: 1
array_parallelism: 16
setup:
  - export MUJOCO_GL=egl
