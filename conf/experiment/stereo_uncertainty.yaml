# @package _global_
# A learned stereo net: IPr against MC-Dropout and Ensembles.
defaults:
  - /perception@stereo_uncertainty.perception: stereo_net
  - /perception@stereo_uncertainty.sgbm: sgbm
  - /introspection@stereo_uncertainty.introspection: pixel_net
  - /labeler@stereo_uncertainty.labeler: cross_sensor_pixel
  - /introspection@stereo_uncertainty.ipr: ipr
  - /baseline@stereo_uncertainty.mc_dropout: mc_dropout
  - /baseline@stereo_uncertainty.ensemble: ensemble
  - /baseline@stereo_uncertainty.kg: kg
  - /evaluation@stereo_uncertainty.evaluation: failure_prediction
  - /evaluation@stereo_uncertainty.compute_cost: compute_cost
  - /evaluation@stereo_uncertainty.hard_case_effects: hard_case_effects

experiment:
  name: stereo_uncertainty
  parts: [stereo_uncertainty]

stereo_uncertainty:
  # the methods compared, in table order: names of the nodes below (each built from its
  # _target_, an ipr_exp.methods.base.UncertaintyMethod). A new method is one class and
  # one config file mounted here: e.g. /baseline@stereo_uncertainty.<name>: <file>
  methods: [ipr, ensemble, mc_dropout, kg]
  # a failure-prediction table is called degenerate (REPORT.md, log, MLflow tag) when F's
  # failure rate is outside [min, max] or F's end-point error is over the limit
  degenerate: {min_failure_rate: 0.01, max_failure_rate: 0.9, max_perception_epe_px: 3.0}
  # F's members: the GA-Net-like nets trained from different seeds (seed + 1000 m); member 0
  # is F, all of them the Ensemble baseline
  stereo_members: 3
  # F's members' weights: init = a folder of committed weights (perception/stereo_weights.py;
  # used only when architecture, training data and seeds match, else trained from scratch);
  # export = write the trained members and their provenance to a folder
  weights: {init: null, export: null}
  # Conformal error bounds (evaluation/conformal.py): intervals estimate +- q sigma at these
  # nominal coverages, q from calibration frames held out of every fit, frames as the
  # exchangeable unit; ACI (step aci_gamma) along each test sequence. The simulator renders
  # `sessions` City sessions for it (sim/presets.py); on your own data name held-out
  # sessions in `patterns` (under dataset.root, in no other split), or none to skip.
  # aci_gamma 0.2: chosen on the calibration sessions alone (day -> night and back, 45-frame
  # streams, scripts/aci_gamma_on_calibration.py): the smallest step within 0.3 points of
  # every level (0.05: 1.2 points off); no test session was read for it.
  conformal: {enabled: true, levels: [0.8, 0.9, 0.95], sessions: 6, frames_per_session: 15,
              patterns: [], aci_gamma: 0.2, min_tag_pixels: 2000}
  # Training and evaluation schedule; the profiles override only what differs (image and
  # crop sizes, lengths). F = the GA-Net-like net (and each Ensemble member), I_F = the
  # pixel introspection net.
  schedule:
    train_frames_per_session: 40  # evenly spaced frames per training session (0: all)
    eval_frames_per_session: 20   # per test session
    crop_height: 96               # I_F's training crops
    crop_width: 160
    stereo_crop: [64, 128]        # F's training crops
    stereo_epochs: 5
    stereo_steps_per_epoch: 250   # 0: one crop per training frame per epoch
    stereo_batch_size: 4
    stereo_lr: 0.004              # peak of the one-cycle schedule
    stereo_weight_decay: 1.0e-4
    stereo_augment: 1.0           # photometric jitter strength (0: none)
    stereo_val_sessions: 1        # last training session(s) held out of F's fit: its learning curve
    introspection_members: 3      # IPr-Ensemble size (member 0 is IPr)
    introspection_epochs: 20
    introspection_lr: 0.004
    introspection_batch_size: 8
    # training frames on which the baselines' sigma_h is NLL-fitted (0: all); the costliest
    # frames to run (S + N passes each)
    calibration_frames: 30
