# A KITTI-odometry-like drive (`ipr-exp sim=kitti_like`): 1226x370 colour, 0.54 m baseline,
# camera 1.65 m above the road, 10 Hz, 8-12 m/s cruise with gentle (<= 20 deg/s) turns,
# no fast-turn stress sessions. fovy 29 deg gives f ~ 718 px at 370 rows, KITTI's focal
# length. This preset wins over the profile's resolution (config.yaml composes sim after
# profile); frames and sessions still come from the profile.
width: 1226
height: 370
fovy_deg: 29.0
baseline_m: 0.54
camera_height_m: 1.65
fps: 10.0
min_speed_mps: 8.0
max_speed_mps: 12.0
max_yaw_rate_deg_s: 20.0
fast_turn_every: 0
straight_weight: 0.8  # long straights between turns, no stops: KITTI's residential drives
stop_probability: 0.0
