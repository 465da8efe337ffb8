paths:
  root: .
  data_dir: ${paths.root}/data
  sim_dir: ${paths.root}/simdata
  results_dir: ${paths.root}/results/${profile.name}
  work_dir: ${paths.root}/intermediate/${profile.name}
mlflow:
  tracking_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///${paths.root}/mlflow.db}
  experiment_name: ipr-exp
  artifact_location: ${paths.root}/mlartifacts
  enabled: true
dataset:
  name: sim
  format: sim
  root: ${paths.sim_dir}/${profile.name}
  generate: true
  train:
  - city/s000
  - city/s001
  - city/s002
  id_test:
  - city/s003
  ood_test:
  - neighborhood/*
sim:
  width: 320
  height: 240
  fovy_deg: 60.0
  baseline_m: 0.5
  camera_height_m: 1.6
  fps: 10.0
  frames_per_session: 150
  sessions:
    city: 4
    neighborhood: 2
  weather:
  - clear
  - wet
  - snow
  - leaves
  - fog
  fast_turn_every: 2
  low_light_every: 2
  hard_cases:
    puddles: true
    own_shadow: true
    moving_shadows: true
    glare: true
    textureless_walls: true
    repetitive_textures: true
    dynamic_objects: true
    low_light: true
  supervisory:
    width: 160
    height: 120
    fovy_deg: 55.0
    min_range_m: 0.5
    max_range_m: 30.0
    noise_a_m: 0.01
    noise_b_per_m: 0.0008
    dropout_random: 0.01
    dropout_dark: 0.7
    dark_albedo: 0.12
    dropout_reflective: 0.85
    dropout_edges: 0.5
    mount_xyz_m:
    - 0.12
    - -0.08
    - 0.05
    mount_rpy_deg:
    - 1.0
    - -3.0
    - 2.0
  reference:
    drift_trans_m_per_sqrt_m: 0.01
    drift_yaw_rad_per_sqrt_m: 0.0005
    noise_trans_m: 0.02
    noise_rot_rad: 0.002
  min_speed_mps: 3.0
  max_speed_mps: 8.0
  shadow_size: 1024
  msaa_samples: 0
  png_compression: 1
  workers: 2
  shard: 0
  num_shards: 1
experiment:
  name: paper
  parts:
  - ivoa
  - stereo_uncertainty
  - ivslam
profile:
  name: default
  description: 320x240, 4 City + 2 Neighborhood sessions, for a laptop-class CPU
stages:
- simulate
- perceive
- label
- train
- evaluate
- report
seed: 0
ivoa: {}
stereo_uncertainty: {}
ivslam: {}
stereo_accuracy: {}
