"""What IV-SLAM's labels can buy the feature ranking, measured on the *training* sessions.

Reads the perceive stage's ORB-SLAM logs (``intermediate/<profile>/ivslam/perceive``) and the
sessions' ground truth, and prints the share of the random-to-ideal gap (the issue's
feature-ranking target) closed by rankings that know more than any image-only cost map:

- ``E[err | tag]``: the mean ground-truth error of the feature's hard-case tag set (the
  pipeline's ``tag_oracle``), a perfect recogniser of every hard case;
- ``E[label | tag]`` and ``E[label | tag, frame]``: the mean *label* (IV-SLAM's normalised
  chi2) of its tag set, overall and within its frame: the most a net that learnt the labels
  exactly, at the resolution of a hard case in one image, could rank;
- ``label``: the feature's own label, clamped to [0, 1] (ties broken at random), and
  ``chi2``: the chi2 it normalises (the pipeline's ``label_oracle``);
- ``E[err | tag, frame]``: the mean true error of its tag set within its frame.

Means are cross-fitted over two random halves (``feature_ranking.tag_oracle``), so a
feature's own value never enters its score. Usage (after ``stages=[perceive]``):

    .venv/bin/python scripts/ranking_bounds.py [HYDRA OVERRIDE ...]
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

import ipr_exp.config  # noqa: F401  (registers the schema)
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation import feature_ranking as fr
from ipr_exp.labelers.spatiotemporal import normalised_chi2
from ipr_exp.perception.vslam.logio import load_logs

ROOT = Path(__file__).resolve().parents[1]


def main(overrides: list[str]) -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivslam", "profile=default",
                                           *overrides])
    perceive = Path(cfg.paths.work_dir) / "ivslam" / "perceive"
    errs, chi2, tags, frames = [], [], [], []
    for k, seq in enumerate(resolve_split(cfg.dataset, "train")):
        path = perceive / f"{seq.environment}_{seq.name}.npz"
        if not path.exists():
            sys.exit(f"{path}: no perceive log; run stages=[perceive] first")
        logs, _, _ = load_logs(path)
        # no cost is ranked here (and logs written before 2026-12-18 stored none at inits)
        logs = [replace(fl, cost=np.zeros(len(fl.uv))) for fl in logs]
        fe = fr.gt_reprojection_errors(logs, seq.poses, lambda i, s=seq: s[i].depth,
                                       seq.calib.K, lambda i, s=seq: s[i].tags)
        errs.append(fe.errors)
        chi2.append(fe.chi2)
        tags.append(fe.tags)
        frames.append(fe.frames + 1_000_000 * k)
    e, tag, frame = np.concatenate(errs), np.concatenate(tags), np.concatenate(frames)
    raw = np.concatenate(chi2)
    label = normalised_chi2(raw)
    tag_frame = tag * 100_000_000 + frame
    scores = {
        "E[err | tag]": fr.tag_oracle(e, tag),
        "E[label | tag]": fr.tag_oracle(label, tag),
        "E[label | tag, frame]": fr.tag_oracle(label, tag_frame),
        "label": label,
        "chi2": raw,
        "E[err | tag, frame]": fr.tag_oracle(e, tag_frame),
    }
    print(f"{len(e)} ORB-SLAM feature observations on {len(errs)} training sessions")
    for name, score in scores.items():
        closed = fr.ranking_table(e, score, 100, int(cfg.seed))["gap_closed"].iloc[0]
        print(f"{name:>24}: gap closed {closed:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
