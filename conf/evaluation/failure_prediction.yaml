# Per-pixel failure prediction: failure = |depth error| > threshold_m against ground truth;
# predicted failure = p(failure) > p_threshold; pixels beyond max_depth_m are out of range.
_target_: ipr_exp.evaluation.failure_prediction.FailurePrediction
threshold_m: 1.0
p_threshold: 0.5
max_depth_m: 20.0
reliability_bins: 10
