# @package _global_
# Paper-scale data: hours on a CPU, meant for a GPU machine or a cluster.
profile:
  name: paper
  description: 640x480, 12 City + 4 Neighborhood sessions of 600 frames
  sim_splits:  # which simulated sessions are train / ID test (OOD test: the schema's neighborhood/*)
    train: ["city/s00[0-8]"]
    id_test: [city/s009, "city/s01*"]
sim:
  width: 640
  height: 480
  frames_per_session: 600
  sessions: {city: 12, neighborhood: 4}
ivoa:
  max_frames_per_session: 0
  introspection: {epochs: 20, samples_per_epoch: 0}
  clustering: {max_points: 3000}
# IV-SLAM at 640x480 with the original settings (20 m RPE segments, gate 20-35 frames).
ivslam:
  delta_m: 20.0
  easy: {sessions: 4}
  testbed: {enabled: true, sessions: {city: 8, neighborhood: 8}, frames_per_session: 1000}
  repeats: {count: 5, workers: 4}
  introspection: {epochs: 20, input_width: 320}
# Learned stereo (IPr vs MC-Dropout / Ensemble), sized for a GPU: 640x480, f*b ~ 208 px m ->
# 128 px reach 1.6 m; use trainer=ddp for several GPUs.
stereo_uncertainty:
  perception: {max_disp: 128, channels: 32, cost_channels: 16}
  kg: {epochs: 4, steps_per_epoch: 1000}
  schedule: {train_frames_per_session: 0, eval_frames_per_session: 100, crop_height: 256,
             crop_width: 512, stereo_crop: [256, 512], stereo_epochs: 20,
             stereo_steps_per_epoch: 1000, stereo_lr: 0.001, introspection_epochs: 30,
             introspection_lr: 0.002, calibration_frames: 0}
