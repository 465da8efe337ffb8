# @package _global_
# Introspective visual SLAM against ORB-SLAM.
defaults:
  - /perception@ivslam.perception: orb_vslam
  - /labeler@ivslam.labeler: spatiotemporal
  - /introspection@ivslam.introspection: costmap_net
  - /ivslam_eval@ivslam: default
  - /evaluation@ivslam.hard_case_effects: hard_case_effects

experiment:
  name: ivslam
  parts: [ivslam]
