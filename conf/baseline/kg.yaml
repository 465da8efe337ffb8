# KG (Kendall and Gal): F's architecture with a log-variance head, fine-tuned from F's
# weights by the Gaussian NLL against ground truth on the training frames
# (src/ipr_exp/baselines/kg_variance.py). Crops: schedule.stereo_crop.
_target_: ipr_exp.baselines.kg_variance.KGVariance
epochs: 2
steps_per_epoch: 200  # 0: one crop per training frame per epoch
batch_size: 4
lr: 0.001             # peak of the one-cycle schedule (F's members: schedule.stereo_lr)
weight_decay: 1.0e-4
augment: 1.0          # photometric jitter strength, as for F
head_channels: 8
max_log_sigma: 4.0    # |log sigma_d| bound (sigma_d in pixels)
min_sigma_m: 0.02     # floor of the depth sigma, as I_F's
inference_batch: 2
