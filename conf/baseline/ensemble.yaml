# Deep Ensemble: all of F's members (stereo_uncertainty.stereo_members nets trained from
# different seeds: initialisation and data order), dropout off at inference; sigma_h as for
# MC-Dropout.
_target_: ipr_exp.baselines.ensemble.EnsembleMethod
uncalibrated_sigma_m: 0.1
# true: the members run as one vectorised pass (torch.func), as on a GPU; time and memory
# grow linearly with the member count. false: one after another (memory of one pass).
parallel: true
