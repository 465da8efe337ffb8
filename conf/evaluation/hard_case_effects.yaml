# hard_case_effects.csv: a perception function's error inside each hard-case tag vs
# untagged pixels. Failure = |depth error| > failure_threshold_m (the paper's 1 m);
# bad-2 = disparity error > bad_px; ground truth beyond max_depth_m is out of range (the
# failure-prediction range); SLAM features use the reprojection error against
failure_threshold_m: ${failure.threshold_m}
bad_px: 2.0
max_depth_m: ${failure.max_depth_m}
loss_window_frames: 3   # frames before a tracking loss whose dominant tag is counted
dominant_share: 0.2     # a tag dominates a frame when it covers at least this share
