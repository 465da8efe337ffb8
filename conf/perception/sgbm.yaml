# Perception function F of the IVOA experiments: OpenCV StereoSGBM (stands in for JPP-C).
# num_disparities 0 = derived from the calibration to reach min_depth_m.
_target_: ipr_exp.perception.sgbm.SGBMDepth
num_disparities: 0
min_depth_m: 1.5
max_depth_m: 40.0
block_size: 5
p1: 8
p2: 32
disp12_max_diff: 1
uniqueness_ratio: 10
speckle_window_size: 100
speckle_range: 2
pre_filter_cap: 63
mode: 3way
