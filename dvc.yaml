# The paper's experiments as DVC stages. Parameters come from params.yaml, which is
# conf/ composed (make params; `dvc exp run -S key=value` re-composes it with Hydra).
# Paths follow the profile in params.yaml (profile.name), default: profile=default.
# The part and report stages depend on the whole package: each runs the pipeline, config,
# tracking and report code besides its own modules, and a hand-kept list went stale.
# simdata/<profile>/ holds every dataset the profile renders, one folder per simulator
# config and seed (seed<seed>-<hash>, and the presets' easy-, testbed- and calib-seed<seed>-<hash>).
stages:
  simulate:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params stages=[simulate]
    deps:  # what rendering imports (the whole package would re-render after any edit)
      - src/ipr_exp/sim
      - src/ipr_exp/data
      - src/ipr_exp/stages/simulate.py
      - src/ipr_exp/pipeline.py
      - src/ipr_exp/config.py
      - src/ipr_exp/cli.py
      - src/ipr_exp/tracking.py
      - src/ipr_exp/progress.py
      - src/ipr_exp/writer_lock.py
      - src/ipr_exp/atomic_io.py
      - src/ipr_exp/config_ranges.py
      - src/ipr_exp/settings
      - src/ipr_exp/report
      - src/ipr_exp/contracts/__init__.py
      - src/ipr_exp/contracts/checkpoints.py
      - src/ipr_exp/contracts/failure.py
      - src/ipr_exp/contracts/ranges.py
      - src/ipr_exp/components.py
      - src/ipr_exp/safe_files.py
      - src/ipr_exp/worker_lifetime.py
    params:
      - seed
      - sim
      - dataset
      - ivslam.easy
      - ivslam.testbed
      - stereo_uncertainty.conformal
      - ivoa.conformal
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
  ivoa:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params experiment.parts=[ivoa]
      stages=[perceive,label,train,evaluate]
    deps:
      - simdata/${profile.name}
      - src/ipr_exp
    params:
      - seed
      - dataset
      - trainer
      - ivoa
    outs:
      - intermediate/${profile.name}/ivoa
      - results/${profile.name}/ivoa_classification.csv:
          cache: false
      - results/${profile.name}/ivoa_classification.md:
          cache: false
      - results/${profile.name}/ivoa_obstacle_errors.csv:
          cache: false
      - results/${profile.name}/ivoa_obstacle_errors.md:
          cache: false
      - results/${profile.name}/ivoa_label_persistence.csv:
          cache: false
      - results/${profile.name}/ivoa_label_persistence.md:
          cache: false
      - results/${profile.name}/ivoa_conformal_sets.csv:
          cache: false
      - results/${profile.name}/ivoa_conformal_sets.md:
          cache: false
    metrics:
      - results/${profile.name}/ivoa_metrics.json:
          cache: false
    plots:
      - results/${profile.name}/ivoa_confusion.png:
          cache: false
      - results/${profile.name}/ivoa_qualitative.png:
          cache: false
      - results/${profile.name}/ivoa_precision_recall.png:
          cache: false
  stereo_uncertainty:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params experiment.parts=[stereo_uncertainty]
      stages=[perceive,label,train,evaluate]
    deps:
      - simdata/${profile.name}
      - src/ipr_exp
      - weights/stereo_net
    params:
      - seed
      - dataset
      - trainer
      - stereo_uncertainty
    outs:
      - intermediate/${profile.name}/stereo_uncertainty
      - results/${profile.name}/failure_prediction_id.csv:
          cache: false
      - results/${profile.name}/failure_prediction_id.md:
          cache: false
      - results/${profile.name}/failure_prediction_ood.csv:
          cache: false
      - results/${profile.name}/failure_prediction_ood.md:
          cache: false
      - results/${profile.name}/compute_cost.csv:
          cache: false
      - results/${profile.name}/compute_cost.md:
          cache: false
      - results/${profile.name}/perception_accuracy.csv:
          cache: false
      - results/${profile.name}/perception_accuracy.md:
          cache: false
      - results/${profile.name}/conformal_coverage.csv:
          cache: false
      - results/${profile.name}/conformal_coverage.md:
          cache: false
    metrics:
      - results/${profile.name}/stereo_uncertainty_metrics.json:
          cache: false
    plots:
      - results/${profile.name}/failure_reliability.png:
          cache: false
      - results/${profile.name}/failure_qualitative.png:
          cache: false
      - results/${profile.name}/compute_cost.png:
          cache: false
      - results/${profile.name}/failure_sparsification.png:
          cache: false
      - results/${profile.name}/stereo_learning_curve.png:
          cache: false
      - results/${profile.name}/conformal_coverage.png:
          cache: false
      - results/${profile.name}/conformal_aci.png:
          cache: false
  ivslam:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params experiment.parts=[ivslam]
      stages=[perceive,label,train,evaluate]
    deps:
      - simdata/${profile.name}
      - src/ipr_exp
    params:
      - seed
      - dataset
      - trainer
      - ivslam
    outs:
      - intermediate/${profile.name}/ivslam
      - results/${profile.name}/slam_aggregate.csv:
          cache: false
      - results/${profile.name}/slam_aggregate.md:
          cache: false
      - results/${profile.name}/slam_per_trajectory.csv:
          cache: false
      - results/${profile.name}/slam_per_trajectory.md:
          cache: false
      - results/${profile.name}/feature_ranking.csv:
          cache: false
      - results/${profile.name}/feature_ranking.md:
          cache: false
      - results/${profile.name}/trajectories:
          cache: false
    metrics:
      - results/${profile.name}/ivslam_metrics.json:
          cache: false
    plots:
      - results/${profile.name}/slam_per_trajectory.png:
          cache: false
      - results/${profile.name}/slam_trajectories.png:
          cache: false
      - results/${profile.name}/slam_features.png:
          cache: false
      - results/${profile.name}/feature_ranking.png:
          cache: false
      - results/${profile.name}/slam_paired_differences.png:
          cache: false
  report:
    cmd: .venv/bin/ipr-exp --config-dir . --config-name params stages=[report]
    deps:
      - src/ipr_exp
      - results/${profile.name}/dataset_summary.csv
      - results/${profile.name}/ivoa_classification.csv
      - results/${profile.name}/failure_prediction_id.csv
      - results/${profile.name}/compute_cost.csv
      - results/${profile.name}/slam_aggregate.csv
    outs:
      - results/${profile.name}/REPORT.md:
          cache: false
