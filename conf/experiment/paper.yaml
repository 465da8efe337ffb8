# @package _global_
# Every experiment of the paper.
defaults:
  - /perception@ivoa.perception: sgbm
  - /perception@ivoa.obstacles: obstacles
  - /labeler@ivoa.labeler: cross_sensor
  - /introspection@ivoa.introspection: patch_classifier
  - /perception@ivslam.perception: orb_vslam
  - /labeler@ivslam.labeler: spatiotemporal
  - /introspection@ivslam.introspection: costmap_net
  - /ivslam_eval@ivslam: default
  - /perception@stereo_uncertainty.perception: stereo_net
  - /introspection@stereo_uncertainty.introspection: pixel_net
  - /labeler@stereo_uncertainty.labeler: cross_sensor_pixel
  - /baseline@stereo_uncertainty.mc_dropout: mc_dropout
  - /baseline@stereo_uncertainty.ensemble: ensemble
  - /trainer@stereo_uncertainty.trainer: cpu
  - /evaluation@stereo_uncertainty.evaluation: failure_prediction
  - /evaluation@stereo_uncertainty.compute_cost: compute_cost

experiment:
  name: paper
  parts: [ivoa, stereo_uncertainty, ivslam]

ivoa:
  max_frames_per_session: 0  # 0 = every frame (profiles cap it)
  val_fraction: 0.1          # last frames of each train session, to monitor training
  clustering: {k: 0, k_min: 2, k_max: 6, max_points: 1500, min_tag_frac: 0.1, perplexity: 30.0}
