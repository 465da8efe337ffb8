# Introspection function I_F of the learned stereo net: per-pixel Gaussian sigma of F's
# depth error from the left image and F's disparity (src/ipr_exp/introspection/pixel_net.py).
_target_: ipr_exp.introspection.pixel_net.PixelIntrospectionNet
channels: 8
max_disp: ${stereo_uncertainty.perception.max_disp}
min_sigma_m: 0.02
max_log_sigma: 6.0
