# Deep Ensemble: `members` nets trained from different seeds (initialisation and data
# order), dropout off at inference; sigma_h as for MC-Dropout.
_target_: ipr_exp.baselines.ensemble.Ensemble
members: 3
uncalibrated_sigma_m: 0.1
