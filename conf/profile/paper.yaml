# @package _global_
# Paper-scale data: hours on a CPU, meant for a GPU machine or a cluster.
profile:
  name: paper
  description: 640x480, 12 City + 4 Neighborhood sessions of 600 frames
sim:
  width: 640
  height: 480
  frames_per_session: 600
  sessions: {city: 12, neighborhood: 4}
dataset:
  train: ["city/s00[0-8]"]
  id_test: [city/s009, "city/s01*"]
  ood_test: [neighborhood/*]
