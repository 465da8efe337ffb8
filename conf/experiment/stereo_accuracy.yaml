# @package _global_
# Accuracy of a stereo perception function against ground-truth disparity (any dataset with
# ground truth, e.g. dataset=middlebury dataset.root=DIR).
# The reference (SGBM) is measured beside any other perception function.
defaults:
  - /perception@stereo_accuracy.perception: sgbm
  - /perception@stereo_accuracy.reference: sgbm

experiment:
  name: stereo_accuracy
  parts: [stereo_accuracy]

stereo_accuracy:
  max_frames_per_session: 10  # frames per sequence (evenly spread); 0 = all
