# IVOA obstacle detection on a depth image (REFERENCE.md section 4). The camera sits level
# at camera_height_m above the road (a meta.json camera_height_m overrides it per session).
_target_: ipr_exp.perception.obstacles.ObstacleDetector
camera_height_m: ${sim.camera_height_m}
obstacle_height_m: 0.3
max_range_m: 10.0
patch_obstacle_frac: 0.05
patch_size_px: 50
patch_stride_px: 30
patch_ref_size: [960, 600]
grid_cell_m: 0.5
grid_width_m: 10.0
