# ipr-exp: every paper experiment on the embedded simulated data.
# Compose: ipr-exp experiment=<ivoa|stereo_uncertainty|ivslam|paper> profile=<fast|default|paper>
defaults:
  - schema
  - dataset: sim
  - experiment: paper
  - trainer: cpu  # every learned part's Lightning trainer (trainer=ddp: several GPUs)
  - profile: default
  - sim: default  # after the profile, so a sim preset (sim=kitti_like) wins over it
  - _self_

seed: 0
stages: [simulate, perceive, label, train, evaluate, report]

hydra:
  job:
    chdir: false
  run:
    # microseconds: two jobs started in the same second get their own folder and log
    dir: ${paths.root}/outputs/${profile.name}/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: ${paths.root}/multirun/${profile.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra:job.num}
  callbacks:
    mlflow_sweep:
      _target_: ipr_exp.tracking.MlflowSweepCallback
    replicates:  # replicates.enabled: aggregate the seeds when the sweep ends
      _target_: ipr_exp.replicates.callback.ReplicatesCallback
