# Stereo ORB-SLAM-style visual SLAM on a GTSAM back end (ipr_exp.perception.vslam).
# Sizes are for 640x480; profiles scale them (conf/profile/*.yaml, ivslam: block).
_target_: ipr_exp.perception.vslam.tracker.SlamSettings
n_features: 1000
scale_factor: 1.2
n_levels: 8
patch_size: 31
fast_threshold: 12
cell_px: 40
max_disparity_px: 128.0
max_depth_baselines: 60.0
subpixel_window: 5
subpixel_search: 5
introspection_aware: false   # per-cell budgets following predicted reliability (IV-SLAM only)
search_radius_px: 15.0
local_search_radius_px: 5.0
min_init_points: 100
min_matches: 10
min_tracked: 30
ba_rounds: 4
ba_iterations: 10
robust_rounds: 2             # Huber kernel removed from round 3 (REFERENCE.md 3)
theta_max: 2.7955            # sqrt(7.815)
local_ba_keyframes: 5
local_ba_iterations: [5, 5]
kf_max_frames: 10
kf_ref_ratio: 0.75
kf_close_tracked_frac: 0.05
kf_close_new_frac: 0.035
max_new_points: 300
reset_min_keyframes: 3
max_local_points: 2000
