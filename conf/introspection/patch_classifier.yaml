# Introspection function I_F of the IVOA experiments: AlexNet-structured patch classifier
# (trained from scratch) whose class probabilities give the piecewise error distribution.
_target_: ipr_exp.introspection.patch_classifier.PatchClassifier
# The network reads a window `context` patches wide around each patch (1 = the patch alone,
# as the original), resized to input_size, plus its image position (`coords`). No mirror
# augmentation with positions: SGBM's blind band is at the left border only.
# stem_stride 2 keeps the 32 px input's detail in the first convolution at the cost of a
# 16 px network (BENCHMARKS.md: SGBM + classifier per 640x480 frame).
input_size: 32
context: 3.0
coords: true
# F's own output over the same window as extra input planes (docs/IVOA.md): inverse depth
# (perception_min_depth_m / depth, 0 where F has none), F has a depth, and F's obstacle
# pixels (the ivoa.obstacles detector). false = the original's image-only input.
perception_input: true
perception_min_depth_m: ${ivoa.perception.min_depth_m}
hflip: false
stem_stride: 2
width_mult: 0.25
hidden: [512, 128]
dropout: 0.5
lr: 0.005
momentum: 0.9
weight_decay: 0.0
batch_size: 64
epochs: 10
samples_per_epoch: 0
alpha_m: 0.5
r_max_m: 10.0
infer_batch_size: 1024
