"""ORB-SLAM against IV-SLAM with the oracle cost on the *training* sessions, with the
evaluate stage's repeats and paired intervals: the check the oracle's map and any consumer
change are chosen by (never the test sessions).

Usage (after ``stages=[perceive,label,train]``):

    .venv/bin/python scripts/oracle_on_training.py [HYDRA OVERRIDE ...]

e.g. ``ivslam.repeats.count=5 ivslam.oracle.high_quantile=0.8``; ``--pose-oracle`` adds the
pose oracle's row, ``--no-map-oracle`` leaves the map-point oracle out. Prints one Markdown
row per method with the paired differences to ORB-SLAM.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd
from hydra import compose, initialize_config_dir

import ipr_exp.config  # noqa: F401  (registers the schema)
from ipr_exp.evaluation import paired_stats, slam_runs
from ipr_exp.experiments.ivslam import _jobs, _tag, train_sequences
from ipr_exp.introspection.oracle_cost import OracleScale, fit_scale

ROOT = Path(__file__).resolve().parents[1]


def paired_cells(per: pd.DataFrame, method: str, cfg) -> str:  # type: ignore[no-untyped-def]
    """`` diff [low, high] | failures diff [low, high] |``: ``method`` minus ORB-SLAM over
    the paired repeats, as the evaluate stage computes it."""
    d = paired_stats.paired_differences(per, method, slam_runs.ORB_SLAM,
                                        float(cfg.ivslam.delta_m),
                                        int(cfg.ivslam.repeats.bootstrap), int(cfg.seed))
    return (f" {d['trans_err_diff']:+.2f} [{d['trans_err_diff_ci_low']:+.2f}, "
            f"{d['trans_err_diff_ci_high']:+.2f}] | {d['failures_diff']:+.1f} "
            f"[{d['failures_diff_ci_low']:+.1f}, {d['failures_diff_ci_high']:+.1f}] |")


def main(overrides: list[str]) -> None:
    pose = "--pose-oracle" in overrides
    no_map = "--no-map-oracle" in overrides
    overrides = [o for o in overrides if not o.startswith("--")]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivslam", "profile=default",
                                           *overrides])
    work = Path(cfg.paths.work_dir) / "ivslam"
    path = work / "model" / "oracle_cost.json"
    scale = OracleScale.load(path)
    ocfg = cfg.ivslam.oracle
    if (scale.low_quantile, scale.high_quantile) != (ocfg.low_quantile, ocfg.high_quantile):
        import numpy as np

        from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors
        from ipr_exp.perception.vslam.logio import load_logs

        errs = []
        for seq in train_sequences(cfg):
            logs, _, _ = load_logs(work / "perceive" / f"{_tag(seq)}.npz")
            errs.append(gt_reprojection_errors(logs, seq.poses, lambda i, s=seq: s[i].depth,
                                               seq.calib.K).errors)
        scale = fit_scale(np.concatenate(errs), float(ocfg.low_quantile),
                          float(ocfg.high_quantile))
    tests = [("training", s) for s in train_sequences(cfg)]
    jobs = [replace(j, model_path=None, oracle_scale=None if no_map else scale,
                    pose_oracle=pose, keep_logs=False)
            for j in _jobs(cfg, tests, work / "model")]
    runs = slam_runs.run_jobs(jobs, int(cfg.ivslam.repeats.workers))
    per = pd.DataFrame([{"method": r.method, "dataset": r.dataset, "trajectory": r.trajectory,
                         "repeat": r.repeat, **r.metrics} for r in runs])
    delta = float(cfg.ivslam.delta_m)
    print(f"oracle knots {scale.low_px:.2f} / {scale.high_px:.2f} px; "
          f"{per['repeat'].nunique()} repeats")
    for method in paired_stats.methods_present(per, slam_runs.METHOD_ORDER):
        agg = paired_stats.repeat_aggregate(per[per["method"] == method], delta)
        line = (f"| {method} | {agg['trans_err_pct']:.2f} | {agg['rot_err_deg_per_m']:.4f} | "
                f"{agg['failures']:.1f} | {agg['mdbf_m']:.0f} |")
        if method != slam_runs.ORB_SLAM:
            line += paired_cells(per, method, cfg)
        print(line)
    # per session: mean over repeats of each method's error and failures (where the
    # aggregate's difference comes from)
    table = per.pivot_table(index="trajectory", columns="method",
                            values=["trans_err_pct", "failures"], aggfunc="mean")
    print(table.round(2).to_string())


if __name__ == "__main__":
    main(sys.argv[1:])
