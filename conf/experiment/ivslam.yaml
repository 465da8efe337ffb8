# @package _global_
# Introspective visual SLAM against ORB-SLAM.
experiment:
  name: ivslam
  parts: [ivslam]
