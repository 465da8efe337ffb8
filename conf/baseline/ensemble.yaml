# Deep Ensemble: `members` nets trained from different seeds (initialisation and data
# order), dropout off at inference; sigma_h as for MC-Dropout.
_target_: ipr_exp.baselines.ensemble.EnsembleMethod
members: 3
uncalibrated_sigma_m: 0.1
# true: the members run as one vectorised pass (torch.func), as on a GPU; time and memory
# grow linearly with `members`. false: one after another (memory of one pass).
parallel: true
