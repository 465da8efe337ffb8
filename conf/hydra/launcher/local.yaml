# Local parallel jobs, one per core: ipr-exp -m hydra/launcher=local seed=0,1
defaults:
  - joblib

n_jobs: 2
