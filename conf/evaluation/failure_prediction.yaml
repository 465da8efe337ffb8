# Per-pixel failure prediction: failure = |depth error| > threshold_m against ground truth
# (the paper's 1 m and 20 m range: the top-level `failure` node, shared with hard_case_effects);
# predicted failure = p(failure) > p_threshold; pixels beyond max_depth_m are out of range.
_target_: ipr_exp.evaluation.failure_prediction.FailurePrediction
threshold_m: ${failure.threshold_m}
p_threshold: 0.5
max_depth_m: ${failure.max_depth_m}
reliability_bins: 10
