# @package _global_
# Every experiment of the paper.
experiment:
  name: paper
  parts: [ivoa, stereo_uncertainty, ivslam]
