# IV-SLAM experiment settings (mounted at `ivslam`).
holdout: null          # leave-one-out fold: "<env>/<session>" of train + id_test (see README)
delta_m: 20.0          # RPE segment length; profiles set it from their trajectory lengths
ranking_shuffles: 1000 # random baseline of the feature ranking: mean of this many shuffles
easy:                  # the easy preset (KITTI's role): clear weather, no hard cases
  enabled: true
  sessions: 2
