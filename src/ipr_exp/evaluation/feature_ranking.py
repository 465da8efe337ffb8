"""Feature ranking: mean ground-truth reprojection error of the top x% of features sorted
randomly (mean of 1000 shuffles), by predicted reliability (low cost first) and ideally
(by the ground-truth error itself). A lower curve means better ranking. As in the paper,
the features ranked are those of the ORB-SLAM run, with the cost the introspection function
predicts at each.

The ground-truth error of a feature, as the paper defines it ("ground truth 3D coordinates
of objects associated with each image feature" and reference poses): its map point's true
3D position (the first observation back-projected with the simulator's depth and pose),
projected with the true pose of the frame, against where the feature was observed.
Reflections, moving objects and moving shadows give errors that grow along the track.

Three oracles bound what a per-image cost map can be asked for, all knowledge no predictor
has: the frame oracle ranks each feature by the mean true error of the *other* features of
its frame (leave one out), the label oracle by the feature's own chi2 in the run, the raw
material of IV-SLAM's labels, and the tag oracle (simulated data) by the mean true error of
the features carrying the same set of hard-case tags (cross-fitted: measured on the other
half of the features): a perfect recogniser of every hard case, which is the most an
image-only net can know of a feature's source. Where errors
are noise around a per-frame level, or where the labels themselves rank poorly, a cost map
learnt from those labels cannot close much more of the gap (measured at profile=default in
docs/IVSLAM.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pandas as pd

from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors
from ipr_exp.perception.vslam.costs import costs_at
from ipr_exp.perception.vslam.records import FrameLog

TOP_PCT = (10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
RANKING_COLUMNS = ("top_pct", "random", "introspection", "ideal", "gap_closed")
ORACLE_COLUMNS = ("frame_oracle", "frame_oracle_gap_closed")
LABEL_ORACLE_COLUMNS = ("label_oracle", "label_oracle_gap_closed")
TAG_ORACLE_COLUMNS = ("tag_oracle", "tag_oracle_gap_closed")
#: shuffles x features drawn at once for the random baseline (bounds its memory)
SHUFFLE_CHUNK_ELEMENTS = 2_000_000


class RankedFeatures(NamedTuple):
    """The features ranked, pooled over sequences: true error, predicted cost, a frame key
    unique across sequences, chi2 and hard-case tags (None unless every sequence has
    tags: the tag oracle needs them all)."""

    errors: np.ndarray
    costs: np.ndarray
    frames: np.ndarray
    chi2: np.ndarray
    tags: np.ndarray | None


def orb_slam_features(runs: dict, by_key: dict, predictor: Callable[[np.ndarray], np.ndarray],
                      method: str) -> RankedFeatures:
    """The features of ``method``'s runs (``runs``: (dataset, trajectory, method) -> run)
    on the sequences with ground-truth depth, each with the cost ``predictor`` gives its
    frame's image and its ground-truth reprojection error."""
    errs, costs, frames, chi2, tags = [], [], [], [], []
    for (dataset, traj, m), run in runs.items():
        seq = by_key[(dataset, traj)]
        if m != method or not seq.has_depth:
            continue
        with_cost = predicted_costs(run.logs, lambda i, s=seq: s[i].left, predictor)
        fe = gt_reprojection_errors(
            with_cost, seq.poses, lambda i, s=seq: s[i].depth, seq.calib.K,
            (lambda i, s=seq: s[i].tags) if seq.has_tags else None)
        errs.append(fe.errors)
        costs.append(fe.costs)
        chi2.append(fe.chi2)
        tags.append(fe.tags if seq.has_tags else None)
        frames.append(fe.frames + 1_000_000 * len(frames))  # unique per sequence
    return RankedFeatures(
        np.concatenate(errs) if errs else np.zeros(0),
        np.concatenate(costs) if costs else np.zeros(0),
        np.concatenate(frames) if frames else np.zeros(0, np.int64),
        np.concatenate(chi2) if chi2 else np.zeros(0),
        np.concatenate(tags) if tags and all(t is not None for t in tags) else None)


def frame_oracle(errors: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Each feature's score: the mean true error of the other features of its frame (the
    overall mean for a frame's only feature). ``frames``: any per-feature frame key, unique
    across sequences."""
    errors = np.asarray(errors, float)
    if not len(errors):
        return np.zeros(0)
    _, inv, count = np.unique(np.asarray(frames), return_inverse=True, return_counts=True)
    total = np.bincount(inv, weights=errors)[inv]
    n = count[inv]
    return np.where(n > 1, (total - errors) / np.maximum(n - 1, 1), errors.mean())


def tag_oracle(errors: np.ndarray, tags: np.ndarray, seed: int = 0) -> np.ndarray:
    """Each feature's score: the mean true error of its tag set (its hard-case tag bits)
    among the features of the *other* half of a random two-way split (the overall mean
    where that half has none). Cross-fitting keeps a feature's own error out of its score,
    and, unlike a leave-one-out mean, does not order a large group by its members' own
    errors reversed (a feature's leave-one-out mean falls as its own error rises)."""
    errors = np.asarray(errors, float)
    if not len(errors):
        return np.zeros(0)
    _, inv = np.unique(np.asarray(tags), return_inverse=True)
    half = np.random.default_rng(seed).random(len(errors)) < 0.5
    out = np.full(len(errors), errors.mean())
    for mine in (half, ~half):
        other = ~mine
        total = np.bincount(inv[other], weights=errors[other], minlength=inv.max() + 1)
        count = np.bincount(inv[other], minlength=inv.max() + 1)
        seen = count[inv[mine]] > 0
        idx = np.flatnonzero(mine)[seen]
        out[idx] = total[inv[idx]] / count[inv[idx]]
    return out


def predicted_costs(logs: list[FrameLog], image_of: Callable[[int], np.ndarray],
                    cost_fn: Callable[[np.ndarray], np.ndarray]) -> list[FrameLog]:
    """Copies of a run's tracked frame logs with each feature's predicted cost, so the
    features of a run that did not use the cost map (ORB-SLAM) can be ranked by it."""
    out = []
    for fl in logs:
        if fl.event == "tracked" and len(fl.uv):
            cmap = np.asarray(cost_fn(image_of(fl.index)), np.float32)
            fl = replace(fl, cost=costs_at(cmap, fl.uv))
        out.append(fl)
    return out


def ranking_table(errors: np.ndarray, costs: np.ndarray, shuffles: int = 1000,
                  seed: int = 0, frames: np.ndarray | None = None,
                  chi2: np.ndarray | None = None,
                  tags: np.ndarray | None = None) -> pd.DataFrame:
    """Mean error of the top x% features: random (mean of shuffles), introspection, ideal;
    with ``frames`` (per-feature frame keys) the :func:`frame_oracle` and its
    ``frame_oracle_gap_closed``; with ``chi2`` (each feature's own chi2 in the run) the
    ``label_oracle``: what the labeler's raw material knows of each observation (the label
    is its normalisation), which no image-only predictor can know better; with ``tags``
    (each feature's hard-case tag bits) the :func:`tag_oracle`: the mean error of its tag
    set, what recognising every hard case perfectly would rank."""
    n = len(errors)
    extra = (list(ORACLE_COLUMNS) if frames is not None else []) + \
        (list(LABEL_ORACLE_COLUMNS) if chi2 is not None else []) + \
        (list(TAG_ORACLE_COLUMNS) if tags is not None else [])
    rows = []
    if n == 0:
        return pd.DataFrame(columns=list(RANKING_COLUMNS) + extra)
    rng = np.random.default_rng(seed)
    ks = np.array([max(1, int(round(n * pct / 100))) for pct in TOP_PCT])
    rand_sum = np.zeros(len(ks))
    chunk = max(1, min(shuffles, SHUFFLE_CHUNK_ELEMENTS // n))
    done = 0
    while done < shuffles:  # chunks keep shuffles x n within memory
        m = min(chunk, shuffles - done)
        perms = np.argsort(rng.random((m, n)), axis=1)
        rand_sum += np.cumsum(errors[perms], axis=1)[:, ks - 1].sum(axis=0)
        done += m
    # ties in the predicted cost (a saturated cost map) are broken at random, so a flat
    # prediction scores like the random baseline instead of inheriting the log order
    curves = {"introspection": np.cumsum(errors[np.lexsort((rng.random(n), costs))]),
              "ideal": np.cumsum(np.sort(errors))}
    if frames is not None:
        curves["frame_oracle"] = np.cumsum(
            errors[np.lexsort((rng.random(n), frame_oracle(errors, frames)))])
    if chi2 is not None:
        curves["label_oracle"] = np.cumsum(errors[np.lexsort((rng.random(n), chi2))])
    if tags is not None:
        curves["tag_oracle"] = np.cumsum(
            errors[np.lexsort((rng.random(n), tag_oracle(errors, tags, seed)))])
    for j, pct in enumerate(TOP_PCT):
        k = ks[j]
        rows.append({"top_pct": pct, "random": float(rand_sum[j] / shuffles / k),
                     **{c: float(v[k - 1] / k) for c, v in curves.items()}})
    table = pd.DataFrame(rows)
    table["gap_closed"] = gap_closed(table)
    for col in ("frame_oracle", "label_oracle", "tag_oracle"):
        if col in curves:
            table[f"{col}_gap_closed"] = gap_closed(table, col)
    return table[list(RANKING_COLUMNS) + extra]


def gap_closed(table: pd.DataFrame, column: str = "introspection") -> float:
    """Share of the area between the random and the ideal ranking curve that ``column``'s
    ranking closes: 0 = random, 1 = ideal (areas by the trapezoid rule over ``top_pct``)."""
    if len(table) < 2:
        return float("nan")
    x = table["top_pct"].to_numpy(float)
    area = {c: float(np.trapezoid(table[c].to_numpy(float), x))
            for c in ("random", column, "ideal")}
    span = area["random"] - area["ideal"]
    return (area["random"] - area[column]) / span if span > 0 else float("nan")
