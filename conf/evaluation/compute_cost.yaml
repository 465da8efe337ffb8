# Compute cost of uncertainty estimation: >= 30 timed runs after warm-up; threads fixed on CPU.
_target_: ipr_exp.evaluation.compute_cost.ComputeCost
runs: 30
warmup: 3
threads: 1
device: auto
