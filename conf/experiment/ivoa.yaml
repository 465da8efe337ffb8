# @package _global_
# Introspective stereo depth on SGBM (the paper's IVOA experiments).
defaults:
  - /perception@ivoa.perception: sgbm
  - /perception@ivoa.obstacles: obstacles
  - /labeler@ivoa.labeler: cross_sensor
  - /introspection@ivoa.introspection: patch_classifier
  - /evaluation@ivoa.hard_case_effects: hard_case_effects

experiment:
  name: ivoa
  parts: [ivoa]

ivoa:
  max_frames_per_session: 0  # 0 = every frame (profiles cap it)
  val_fraction: 0.1          # last frames of each train session, to monitor training
  # The price of a missed obstacle in false ones when choosing the operating point on the
  # held-out training frames: a missed obstacle drives the robot into something, a false
  # one only stops it (issue 30). Fixed before any test result under it was read.
  missed_obstacle_cost: 5.0
  # conformal class sets over TP / TN / FP / FN (evaluation/ivoa_conformal.py), calibrated
  # on City sessions held out of every fit (the simulator renders `sessions` of them,
  # sim/presets.py, shared with the learned-stereo part when the counts match); on your
  # own data name held-out sessions in `patterns`, or none to skip
  conformal: {enabled: true, levels: [0.8, 0.9, 0.95], sessions: 6, frames_per_session: 30,
              patterns: []}
  # frame_wide_tags: conditions that cover whole frames (their own column, never a
  # cluster's source: they would win every cluster of their frames)
  clustering: {k: 0, k_min: 2, k_max: 6, max_points: 1500, min_tag_frac: 0.1, perplexity: 30.0,
               frame_wide_tags: [low_light]}
