# @package _global_
# A learned stereo net: IPr against MC-Dropout and Ensembles.
defaults:
  - /perception@stereo_uncertainty.perception: stereo_net
  - /introspection@stereo_uncertainty.introspection: pixel_net
  - /labeler@stereo_uncertainty.labeler: cross_sensor_pixel
  - /baseline@stereo_uncertainty.mc_dropout: mc_dropout
  - /baseline@stereo_uncertainty.ensemble: ensemble
  - /trainer@stereo_uncertainty.trainer: cpu
  - /evaluation@stereo_uncertainty.evaluation: failure_prediction
  - /evaluation@stereo_uncertainty.compute_cost: compute_cost
  - /evaluation@stereo_uncertainty.hard_case_effects: hard_case_effects

experiment:
  name: stereo_uncertainty
  parts: [stereo_uncertainty]
