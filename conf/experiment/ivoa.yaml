# @package _global_
# Introspective stereo depth on SGBM (the paper's IVOA experiments).
experiment:
  name: ivoa
  parts: [ivoa]
