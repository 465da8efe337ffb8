# @package _global_
# CI: tiny images, few frames; the whole pipeline in minutes.
profile:
  name: fast
  description: tiny images and few frames, for tests and CI
sim:
  width: 160
  height: 120
  frames_per_session: 12
  sessions: {city: 3, neighborhood: 1}
dataset:
  train: [city/s000, city/s001]
  id_test: [city/s002]
  ood_test: [neighborhood/*]
