# Compute cost of uncertainty estimation: >= 30 timed runs after warm-up for a reported figure
# (5 is the floor: profile=fast checks the table, not the figure); threads fixed on CPU.
_target_: ipr_exp.evaluation.compute_cost.ComputeCost
runs: 30
warmup: 3
threads: 1
device: auto
