# @package _global_
# Every experiment of the paper: the three presets composed, nothing repeated here.
defaults:
  - ivoa
  - stereo_uncertainty
  - ivslam
  - _self_

experiment:
  name: paper
  parts: [ivoa, stereo_uncertainty, ivslam]
