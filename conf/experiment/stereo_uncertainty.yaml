# @package _global_
# A learned stereo net: IPr against MC-Dropout and Ensembles.
defaults:
  - /perception@stereo_uncertainty.perception: stereo_net
  - /perception@stereo_uncertainty.sgbm: sgbm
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

stereo_uncertainty:
  # a failure-prediction table is called degenerate (REPORT.md, log, MLflow tag) when F's
  # failure rate is outside [min, max] or F's end-point error is over the limit
  degenerate: {min_failure_rate: 0.01, max_failure_rate: 0.9, max_perception_epe_px: 3.0}
  # F's Ensemble members: init = a folder of committed weights (perception/stereo_weights.py;
  # used only when architecture, training data and seeds match, else trained from scratch);
  # export = write the trained members and their provenance to a folder
  weights: {init: null, export: null}
