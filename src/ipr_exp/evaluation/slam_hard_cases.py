"""Which hard cases make SLAM fail: the hard-case tag before each tracking failure, and
ORB-SLAM's feature reprojection error inside each tag against untagged features."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ipr_exp.evaluation import hard_case_effects as hce
from ipr_exp.evaluation.slam_metrics import path_length
from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors

FAILURE_COLUMNS = ["method", "dataset", "trajectory", "frame", "distance_m", "dominant_tag",
                   "tag_share"]


def failure_table(runs: dict[tuple[str, str, str], Any], seqs: dict[tuple[str, str], Any],
                  window: int, min_share: float) -> pd.DataFrame:
    """One row per failure of each (dataset, trajectory, method) run: where, after how many
    metres, and which hard-case tag covered most of the ``window`` frames before it
    ("none" under ``min_share``, empty for data without tags)."""
    rows = []
    for (dataset, traj, method), slam in runs.items():
        seq = seqs[(dataset, traj)]
        names = hce.tag_names(seq.meta) if seq.has_tags else []
        for f in slam.failures:
            dist = path_length(seq.poses[: f + 1]) if seq.poses is not None else float("nan")
            row = {"method": method, "dataset": dataset, "trajectory": traj, "frame": int(f),
                   "distance_m": dist, "dominant_tag": "", "tag_share": float("nan")}
            if names:
                fr = np.stack([hce.tag_shares(seq[i].tags, len(names))
                               for i in range(max(0, f - window), max(1, f))])
                mean = fr.mean(axis=0)
                k = int(np.argmax(mean))
                row["dominant_tag"] = names[k] if mean[k] >= min_share else "none"
                row["tag_share"] = float(mean[k])
            rows.append(row)
    return pd.DataFrame(rows, columns=FAILURE_COLUMNS)


def effects_table(runs: list[tuple[str, Any, Any]], method: str, window: int,
                  min_share: float) -> pd.DataFrame | None:
    """Per dataset of the (dataset, sequence, SLAM run) triples: the feature reprojection
    error (vs ground-truth points and poses) inside each hard-case tag vs untagged
    features, and which tag dominated the ``window`` frames before each tracking loss.
    None when no dataset has tags."""
    tables = []
    by_dataset: dict[str, list[tuple[Any, Any]]] = {}
    for dataset, seq, slam in runs:
        by_dataset.setdefault(dataset, []).append((seq, slam))
    for dataset, items in by_dataset.items():
        names = hce.tag_names(items[0][0].meta)
        errs, tags, sess, shares = [], [], [], []
        for k, (seq, slam) in enumerate(items):
            fe = gt_reprojection_errors(
                slam.logs, seq.poses, lambda i, s=seq: s[i].depth, seq.calib.K,
                lambda i, s=seq: s[i].tags)
            e, t = fe.errors, fe.tags
            errs.append(e)
            tags.append(t)
            sess.append(np.full(len(e), k))
            need = sorted({i for f in slam.failures for i in range(max(0, f - window), f)})
            fr = np.zeros((len(seq), len(names)))
            for i in need:
                fr[i] = hce.tag_shares(seq[i].tags, len(names))
            shares.append(hce.precursor_shares(slam.failures, fr, window))
        if not names:
            continue
        tables.append(hce.feature_effects(np.concatenate(errs), np.concatenate(tags), names,
                                          method, dataset, np.concatenate(sess)))
        sh = np.concatenate(shares)
        if len(sh):
            tables.append(hce.loss_precursors(sh, names, method, dataset, min_share))
    return pd.concat(tables, ignore_index=True) if tables else None
