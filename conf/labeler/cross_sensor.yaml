# Labeler L_F by consistency across sensors: TP/TN/FP/FN per patch against the supervisory
# depth sensor (registered into the left camera), tolerance max(tolerance_m, frac * ref).
_target_: ipr_exp.labelers.cross_sensor.CrossSensorLabeler
reference: supervisory
tolerance_m: 0.5
tolerance_frac: 0.1
min_valid_frac: 0.5
