# Lightning's DDP: every GPU of the machine (or `devices` CPU processes with gloo), `num_nodes`
# machines. ddp_spawn starts the workers inside each fit, so the pipeline's other stages run
# once; use strategy=ddp under torchrun/SLURM. deterministic=warn: trilinear upsampling has no
# deterministic CUDA backward. The other settings are cpu.yaml's.
defaults:
  - cpu
  - _self_

accelerator: auto
devices: auto
strategy: ddp_spawn
deterministic: warn
num_threads: 0
