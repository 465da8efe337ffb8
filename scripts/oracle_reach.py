"""Can a cost map reach the features that carry ORB-SLAM's pose error? Measured on the
*training* sessions (where the oracle's map is chosen), from the perceive stage's logs.

For every ORB-SLAM feature observation with a ground-truth reprojection error (against its
map point's true position, ``labelers.gt_reprojection``), binned by that
error at the oracle's knots (``model/oracle_cost.json``: cost 0 below the low knot, 1 above
the high one), it prints:

- the share of observations in the bin and the share of them that were *inliers* of the
  final pose optimisation round (outliers are already gated out at ORB-SLAM's chi2 gate,
  so a lower Huber threshold cannot do anything more for them);
- the bin's share of the squared error of all inliers (what pulls the pose);
- the Spearman correlation, over tracked frames, between a frame's RMS inlier error and
  its frame-to-frame pose error against ground truth (does the feature error explain the
  pose error, or is the pose error elsewhere, e.g. in frames with few features).

Usage (after ``stages=[perceive,label,train]``):

    .venv/bin/python scripts/oracle_reach.py [HYDRA OVERRIDE ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from scipy.stats import spearmanr

import ipr_exp.config  # noqa: F401  (registers the schema)
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation import feature_ranking as fr
from ipr_exp.introspection.oracle_cost import OracleScale
from ipr_exp.perception.vslam.logio import load_logs

ROOT = Path(__file__).resolve().parents[1]


def _frame_pose_errors(logs: list, poses: np.ndarray) -> dict[int, float]:
    """Frame-to-frame translation error (m) of each tracked frame against ground truth."""
    out: dict[int, float] = {}
    prev = None
    for fl in logs:
        if fl.event != "tracked" or fl.T_wc is None:
            prev = fl if fl.event == "init" else None
            continue
        if prev is not None and prev.T_wc is not None and prev.map_id == fl.map_id:
            est = np.linalg.inv(prev.T_wc) @ fl.T_wc
            ref = np.linalg.inv(poses[prev.index]) @ poses[fl.index]
            out[fl.index] = float(np.linalg.norm(est[:3, 3] - ref[:3, 3]))
        prev = fl
    return out


def main(overrides: list[str]) -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivslam", "profile=default",
                                           *overrides])
    work = Path(cfg.paths.work_dir) / "ivslam"
    scale = OracleScale.load(work / "model" / "oracle_cost.json")
    e_all, inl_all, frame_err, frame_pose = [], [], [], []
    for seq in resolve_split(cfg.dataset, "train"):
        path = work / "perceive" / f"{seq.environment}_{seq.name}.npz"
        if not path.exists():
            sys.exit(f"{path}: no perceive log; run stages=[perceive] first")
        logs, _, _ = load_logs(path)
        by_index = {fl.index: fl for fl in logs}
        fe = fr.gt_reprojection_errors(logs, seq.poses, lambda i, s=seq: s[i].depth,
                                       seq.calib.K)
        inl = np.array([bool(by_index[int(f)].inlier[int(j)])
                        for f, j in zip(fe.frames, fe.feature, strict=True)])
        e_all.append(fe.errors)
        inl_all.append(inl)
        pose_err = _frame_pose_errors(logs, seq.poses)
        for f in np.unique(fe.frames):
            m = (fe.frames == f) & inl
            if m.sum() >= 5 and int(f) in pose_err:
                frame_err.append(float(np.sqrt(np.mean(fe.errors[m] ** 2))))
                frame_pose.append(pose_err[int(f)])
    e, inl = np.concatenate(e_all), np.concatenate(inl_all)
    lo, hi = scale.low_px, scale.high_px
    print(f"{len(e)} observations; oracle knots {lo:.2f} px (cost 0) .. {hi:.2f} px (cost 1)")
    mass = np.sum(e[inl] ** 2)
    print("| true error | share of observations | inlier share | share of inliers' "
          "squared error |")
    print("|:--|--:|--:|--:|")
    for name, m in ((f"< {lo:.1f} px", e < lo), (f"{lo:.1f}-{hi:.1f} px", (e >= lo) & (e < hi)),
                    (f">= {hi:.1f} px", e >= hi)):
        print(f"| {name} | {m.mean():.3f} | {inl[m].mean() if m.any() else np.nan:.3f} | "
              f"{np.sum(e[m & inl] ** 2) / mass:.3f} |")
    rho = spearmanr(frame_err, frame_pose).statistic if len(frame_err) > 2 else np.nan
    print(f"Spearman(frame RMS inlier error, frame-to-frame pose error) = {rho:.2f} over "
          f"{len(frame_err)} frames")


if __name__ == "__main__":
    main(sys.argv[1:])
