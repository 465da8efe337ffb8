# Lightning on one CPU process; deterministic for reproducible runs from the seed.
_target_: ipr_exp.training.trainer.TrainerSettings
accelerator: cpu
devices: 1
num_nodes: 1
strategy: auto
process_group_backend: null
precision: 32-true
deterministic: true
log_every_n_steps: 10
enable_progress_bar: false
# torch intra-op threads for every part's stages, training and inference (0 = torch's
# default). 1: on a small
# shared CPU, 2 OpenMP threads competing with other jobs ran the stereo net 10x slower.
num_threads: 1
