# Spatio-temporal labels (REFERENCE.md 3): frame gate vs reference poses, GP cost maps.
_target_: ipr_exp.labelers.spatiotemporal.SpatioTemporalLabeler
min_back: 20          # keyframe 20-35 frames back (profiles with short sessions scale this)
max_back: 35
chi2_gate: 12.59      # 95%, 6 dof
info_rot: 2000.0
info_trans: 200.0
info_reference_focal_px: 718.0  # the values above are KITTI's (f ~ 718 px); scaled by (f / 718)^2
min_speed_mps: 0.3
min_rot_deg_s: 10.0
min_seen: 3           # features seen fewer than 3 times are dropped
min_features: 5
dof: 3
gp:                   # on a 0-255 scale, pixels at reference_width, scaled to the image
  signal_std: 80.0
  length_scale_px: 100.0
  noise_std: 20.0
  bin_px: 40.0
  stride_px: 20.0
  var_threshold: 50.0
  reference_width: 960
