# @package _global_
# CI: tiny images, few frames; the whole pipeline in minutes.
profile:
  name: fast
  description: tiny images and few frames, for tests and CI
  sim_splits:  # which simulated sessions are train / ID test (OOD test: the schema's neighborhood/*)
    train: [city/s000, city/s001]
    id_test: [city/s002]
sim:
  width: 160
  height: 120
  frames_per_session: 12
  start_speed_mps: 3.0  # 12 frames from rest would cover under a metre
  sessions: {city: 3, neighborhood: 1}
ivoa:
  max_frames_per_session: 12
  conformal: {sessions: 1, frames_per_session: 12}
  introspection: {epochs: 5, samples_per_epoch: 6000}
  clustering: {max_points: 300}
# IV-SLAM at 160x120, 12-frame sessions (~5 m): small pyramid and windows, gate 3-8 frames
# back instead of 20-35, RPE over 2 m segments.
ivslam:
  delta_m: 2.0
  easy: {sessions: 1}
  # one tiny test-bed session and two repeats, so CI runs every path of the evaluation
  # (neighborhood: 0 named: a dict override merges, and the default's two would stay)
  testbed: {enabled: true, sessions: {city: 1, neighborhood: 0}, frames_per_session: 12}
  repeats: {count: 2, start_step_frames: 1, bootstrap: 200}
  # tiny, low-texture images: fewer pyramid levels, a lower FAST threshold (chosen on
  # the training sessions city/s000-s001); pixel settings scale with the image width
  perception: {n_levels: 3, fast_threshold: 6, min_matches: 6, min_tracked: 8,
               failure_keyframes: 0}
  # few features per GP length scale at this size: longer kernel, looser mask
  labeler: {min_back: 3, max_back: 8, min_seen: 2,
            gp: {length_scale_px: 200.0, var_threshold: 800.0}}
  introspection: {width_mult: 0.35, decoder_channels: 16, epochs: 2, batch_size: 4,
                  input_width: 96}
# Learned stereo (IPr vs MC-Dropout / Ensemble): 160x120, f*b ~ 52 px m -> 32 px reach 1.6 m.
stereo_uncertainty:
  perception: {max_disp: 32, channels: 8, cost_channels: 4}
  kg: {epochs: 1, steps_per_epoch: 0}
  schedule: {train_frames_per_session: 6, eval_frames_per_session: 4, crop_height: 48,
             crop_width: 96, stereo_crop: [48, 96], stereo_epochs: 2,
             stereo_steps_per_epoch: 0, stereo_lr: 0.002, introspection_epochs: 3,
             introspection_batch_size: 4, calibration_frames: 0}
  conformal: {sessions: 1, frames_per_session: 12}
  # the table's wiring, not its figures (which need >= 30 runs at a real size): a third of
  # the stereo evaluate stage's time went into timing F's pass
  compute_cost: {runs: 10, warmup: 1}
