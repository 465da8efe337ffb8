# MobileNetV2 (dilated, output stride 8) + C1 deep-supervision decoder; SGD (REFERENCE.md 3).
_target_: ipr_exp.introspection.costmap_net.CostmapNetSettings
width_mult: 1.0
decoder_channels: 64
weights_path: null    # optional local MobileNetV2 weights (nothing is downloaded)
lr: 0.02
momentum: 0.9
weight_decay: 0.0001
epochs: 10
batch_size: 8
input_width: 320
resume: true
# left: the left image, as the original. stereo: left and right images (6 input channels),
# so the net sees the stereo evidence a map point's depth comes from (docs/IVSLAM.md)
views: left
# c1: the original's head at output stride 8. skip: the same head refined with the encoder's
# stride-4 and stride-2 features, so per-feature labels a few pixels wide can be represented
decoder: c1
# The original's auxiliary-head weight (0.4) and exported cost sigmoid(20 (prediction - 0.5))
# are module constants of ipr_exp.introspection.costmap_net (AUX_WEIGHT, EXPORT_SLOPE,
# EXPORT_CENTER), not repeated here.
