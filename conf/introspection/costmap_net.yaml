# MobileNetV2 (dilated, output stride 8) + C1 deep-supervision decoder; SGD (REFERENCE.md 3).
_target_: ipr_exp.introspection.costmap_net.CostmapNetSettings
width_mult: 1.0
decoder_channels: 64
aux_weight: 0.4
weights_path: null    # optional local MobileNetV2 weights (nothing is downloaded)
lr: 0.02
momentum: 0.9
weight_decay: 0.0001
epochs: 10
batch_size: 8
input_width: 320
resume: true
# exported cost c = sigmoid(slope (prediction - center)); the original's 20 and 0.5
export_slope: 20.0
export_center: 0.5
