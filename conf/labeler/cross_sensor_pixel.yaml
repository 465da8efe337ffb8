# Per-pixel cross-sensor errors of F's depth against the supervisory sensor (IPr's labels).
_target_: ipr_exp.labelers.cross_sensor.CrossSensorPixelLabeler
reference: supervisory
