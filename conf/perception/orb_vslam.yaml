# Stereo ORB-SLAM-style visual SLAM on a GTSAM back end (ipr_exp.perception.vslam).
# Pixel settings and feature counts are given for a 640 px wide image and scaled with the
# dataset's image width when SLAM sees its first frame (SlamSettings.for_width), so KITTI
# (1226 px) gets ~1900 features and 30 px search radii, a 320 px simulation 500 and 7.5 px.
_target_: ipr_exp.perception.vslam.settings.SlamSettings
reference_width: 640
n_features: 1000
scale_factor: 1.2
n_levels: 8
patch_size: 31
fast_threshold: 7            # ORB-SLAM2's minThFAST; the strongest per cell are kept
cell_px: 40
max_disparity_px: 128.0
max_depth_baselines: 120.0     # far stereo points still fix rotation (GTSAM weighs them in pixels)
stereo_ratio: 0.9            # best / second-best descriptor distance along the row
subpixel_window: 5
subpixel_search: 5
introspection_aware: false   # per-cell budgets following predicted reliability (IV-SLAM only)
search_radius_px: 15.0       # constant-velocity projection search (doubled if < 20 matches)
local_search_radius_px: 5.0  # local-map search from the optimised pose
min_init_points: 100
min_matches: 10
min_tracked: 30
pnp_window_px: 160.0         # fallback: descriptor matches within this of the last pose's projection
pnp_reprojection_px: 4.0     # RANSAC PnP inlier threshold
pnp_ratio: 0.8               # best / second-best descriptor distance
pnp_iterations: 100
recheck_ratio: 0.5           # also try the PnP path when inliers < this x the last frame's
ba_rounds: 4
ba_iterations: 10
robust_rounds: 3             # Huber kernel in rounds 1-3, removed in round 4 (REFERENCE.md 3)
motion_only_solver: vectorised  # or gtsam: the same error, ~10x slower (docs/IVSLAM.md)
cost_information: false      # true: the cost also scales each edge's information by (1-c)^2
cost_memory: frame           # or point_mean: an edge reads its map point's mean cost (docs/IVSLAM.md)
# theta_max: sqrt(7.815), backend.THETA_MAX_STEREO (the dataclass default; not repeated here)
local_ba_keyframes: 5
local_ba_iterations: [5, 10] # 5 robust, then 10 without kernel and gated outliers (REFERENCE.md 3)
kf_max_frames: 10
kf_ref_ratio: 0.75
kf_close_tracked_frac: 0.05
kf_close_new_frac: 0.035
kf_min_tracked: 15
close_depth_baselines: 35.0  # ORB-SLAM2's "close" stereo points (ThDepth)
max_new_points: 300
failure_keyframes: 3         # a lost map with more than this many keyframes is a failure
max_local_points: 2000
min_features: 0              # floor on the scaled feature count (the default profile: 1000)
