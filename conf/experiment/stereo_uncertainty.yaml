# @package _global_
# A learned stereo net: IPr against MC-Dropout and Ensembles.
experiment:
  name: stereo_uncertainty
  parts: [stereo_uncertainty]
