# The paper's experiments as DVC stages. Parameters come from params.yaml, which is
# conf/ composed (make params; `dvc exp run -S key=value` re-composes it with Hydra).
# Paths follow the profile in params.yaml (profile.name), default: profile=default.
stages:
  simulate:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params stages=[simulate]
    deps:
      - src/ipr_exp/sim
      - src/ipr_exp/data
      - src/ipr_exp/stages/simulate.py
    params:
      - seed
      - sim
      - dataset
    outs:
      - simdata/${profile.name}
      - results/${profile.name}/dataset_summary.md:
          cache: false
    metrics:
      - results/${profile.name}/dataset_metrics.json:
          cache: false
    plots:
      - results/${profile.name}/dataset_summary.csv:
          cache: false
          x: session
          y: distance_m
      - results/${profile.name}/dataset_samples.png:
          cache: false
  report:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params stages=[report]
    deps:
      - src/ipr_exp/stages/report.py
      - src/ipr_exp/report
      - results/${profile.name}/dataset_summary.csv
    outs:
      - results/${profile.name}/REPORT.md:
          cache: false
