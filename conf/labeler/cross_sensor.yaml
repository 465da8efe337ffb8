# Labeler L_F by consistency across sensors: TP/TN/FP/FN per patch against the supervisory
# depth sensor (registered into the left camera), tolerance max(tolerance_m, frac * ref).
_target_: ipr_exp.labelers.cross_sensor.CrossSensorLabeler
reference: supervisory
tolerance_m: 0.5
tolerance_frac: 0.1
# A patch is labelled when the supervisory sensor covers at least this share of it. 0.4
# (was 0.5): on the default profile's training sessions it gives 1,043 FN patches instead of
# 946, with the labels' disagreement with ground truth unchanged (0.22 %).
min_valid_frac: 0.4
