# IV-SLAM experiment settings (mounted at `ivslam`).
holdout: null          # leave-one-out fold: "<env>/<session>" of train + id_test (see README)
delta_m: 20.0          # RPE segment length; profiles set it from their trajectory lengths
ranking_shuffles: 1000 # random baseline of the feature ranking: mean of this many shuffles
easy:                  # the easy preset (KITTI's role): clear weather, no hard cases
  enabled: true
  sessions: 2
testbed:               # the SLAM test bed: more challenging sessions, SLAM only (sim/presets.py)
  enabled: false       # the default and paper profiles switch it on
  sessions: {city: 2, neighborhood: 2}
  frames_per_session: 150
repeats:               # every method runs each test session this often (paired statistics)
  count: 1             # R; the default profile: 5
  start_step_frames: 2 # repeat r starts at frame r * this (frames before it are not seen)
  noise_std: 1.0       # Gaussian sensor noise (grey levels) added to both images, seeded per
                       # (seed, repeat, session, frame); 0 turns it off
  workers: 1           # processes running (session, repeat) jobs; the default profile: 2
  bootstrap: 2000      # resamples of the paired bootstrap interval (95 %)
pose_oracle:           # IV-SLAM (pose oracle): each matched edge's cost from its chi2 at the
  enabled: true        # reference's motion since the last tracked frame (the headroom of a
                       # perfect per-feature cost; needs reference poses, no depth)
oracle:                # IV-SLAM (oracle cost): each feature's cost from its map point's true
  enabled: false       # position (needs ground-truth depth). Off: on the training sessions it
                       # gained nothing and failed more (docs/IVSLAM.md); true adds its row
  low_quantile: 0.5    # cost 0 at or under this quantile of the training features' errors,
  high_quantile: 0.9   # 1 at or over this one, linear between (chosen on training sessions)
calibration:           # the exported cost: the net's training predictions' low quantile ->
  enabled: true        # cost 0.1, high quantile -> 0.9 (the original's fixed
  low_quantile: 0.5    # sigmoid(20 (pred - 0.5)) when off)
  high_quantile: 0.9
