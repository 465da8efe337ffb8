# Spatio-temporal labels (REFERENCE.md 3): frame gate vs reference poses, GP cost maps.
_target_: ipr_exp.labelers.spatiotemporal.SpatioTemporalLabeler
min_back: 20          # keyframe 20-35 frames back (profiles with short sessions scale this)
max_back: 35
# The original's fixed gates are module constants of ipr_exp.labelers.spatiotemporal, not
# repeated here: chi2_gate (CHI2_POSE_6DOF, 95% 6 dof), info_rot / info_trans
# (POSE_INFO_ROT / POSE_INFO_TRANS), min_speed_mps / min_rot_deg_s (MIN_SPEED_MPS /
# MIN_ROT_DEG_S) and dof (STEREO_EDGE_DOF).
info_reference_focal_px: 718.0  # the gate's information is KITTI's (f ~ 718 px); scaled by (f / 718)^2
min_seen: 3           # features seen fewer than 3 times are dropped
min_features: 5
gp:                   # on a 0-255 scale, pixels at reference_width, scaled to the image
  # the original's signal / noise std, bin, stride and reference width are module
  # constants of ipr_exp.labelers.costmap_gp; the two below are tuned per profile
  length_scale_px: 100.0
  var_threshold: 50.0
# null: the GP above densifies the labels (REFERENCE.md s3). A radius (px at the GP's
# reference width, scaled like it): each labelled feature keeps its own value in a disk and
# the mask is the disks' union (labelers.costmap_gp.paint_sparse)
sparse_radius_px: null
# observation: each feature's own error (REFERENCE.md s3). point_mean: each labelled
# observation gets its map point's mean over the run's labelled frames (docs/IVSLAM.md)
label_scope: observation
