# Lightning's DDP: every GPU of the machine (or `devices` CPU processes with gloo), `num_nodes`
# machines. ddp_spawn starts the workers inside each fit, so the pipeline's other stages run
# once; use strategy=ddp under torchrun/SLURM. deterministic=warn: trilinear upsampling has no
# deterministic CUDA backward.
_target_: ipr_exp.training.trainer.TrainerSettings
accelerator: auto
devices: auto
num_nodes: 1
strategy: ddp_spawn
process_group_backend: null
precision: 32-true
deterministic: warn
log_every_n_steps: 10
enable_progress_bar: false
num_threads: 0
