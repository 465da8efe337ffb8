# Perception function F for the learned-stereo experiments: a GA-Net-like net
# (src/ipr_exp/perception/stereo_net.py). max_disp: full-resolution disparity range (a
# multiple of downsample); dropout after every ReLU (also MC-Dropout's rate); half_stage:
# the residual stage at 1/2 resolution; refine_channels: the full-resolution refinement
# (0 = none).
_target_: ipr_exp.perception.stereo_net.GANetLike
max_disp: 64
channels: 16
cost_channels: 8
dropout: 0.1
downsample: 4
lga_kernel: 5
min_disparity: 0.25
half_stage: true
refine_channels: 16
