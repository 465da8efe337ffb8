# MC-Dropout: one net, dropout on at inference, `samples` passes. sigma_h is NLL-calibrated
# on the training data; the -Uncalib row uses uncalibrated_sigma_m (see baselines/calibration.py).
_target_: ipr_exp.baselines.mc_dropout.MCDropoutMethod
samples: 3
uncalibrated_sigma_m: 0.1
seed: null
# true: the samples are one batch of `samples` copies of the input, as on a GPU; time and
# memory grow linearly with `samples`. false: one pass after another (memory of one pass).
parallel: true
