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

from ipr_exp.perception.vslam.tracker import FrameLog, costs_at, nearest_pixels

TOP_PCT = (10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
RANKING_COLUMNS = ("top_pct", "random", "introspection", "ideal", "gap_closed")
ORACLE_COLUMNS = ("frame_oracle", "frame_oracle_gap_closed")
LABEL_ORACLE_COLUMNS = ("label_oracle", "label_oracle_gap_closed")
TAG_ORACLE_COLUMNS = ("tag_oracle", "tag_oracle_gap_closed")
#: shuffles x features drawn at once for the random baseline (bounds its memory)
SHUFFLE_CHUNK_ELEMENTS = 2_000_000


class FeatureErrors(NamedTuple):
    """Per feature tracked between consecutive frames of the same map."""

    errors: np.ndarray  # ground-truth reprojection error, px
    costs: np.ndarray  # the cost the run's log holds for it
    tags: np.ndarray  # hard-case tag bits under the keypoint (0 without tags)
    frames: np.ndarray  # index of the frame it was observed in
    chi2: np.ndarray  # its edge's chi2 in the run's last pose-optimisation round
    feature: np.ndarray | None = None  # its index among its frame log's features
    point: np.ndarray | None = None  # its map point, unique per run (map id, point id)


def gt_reprojection_errors(logs: list[FrameLog], poses: np.ndarray, depth_of: object,
                           K: np.ndarray, tags_of: object = None) -> FeatureErrors:
    """The paper's ground-truth reprojection error of every observation of a map point after
    its first: the point's true 3D position (its first observation back-projected with the
    ground-truth depth and pose) projected with the true pose of the later frame, against
    where the feature was observed. Anchoring at the map point, not at the previous frame,
    lets errors that accumulate along a track (a moving object, a reflection, a shadow
    sliding over the ground, a keypoint drifting along an edge) show, as in the IV-SLAM
    labels (chi2 against the refined map point). Points whose first observation has no
    valid depth are not scored; a new map re-anchors its points.
    An observation whose true point lies behind the camera, or projects farther off than
    the image diagonal, is a gross mismatch: its error is the diagonal, so one point
    passing next to the camera (a projection dividing by a depth near 0, up to 1e5 px on
    our data) does not outweigh every other feature in the curves' means.
    ``depth_of(i)`` / ``tags_of(i)`` return frame i's GT depth / tag map (tags 0 without)."""
    errs, costs, tags, frames, chi2, feature, point = [], [], [], [], [], [], []
    Kinv = np.linalg.inv(K)
    anchors: dict[tuple[int, int], np.ndarray | None] = {}
    diagonal = np.inf
    for fl in sorted(logs, key=lambda f: f.index):
        if fl.event not in ("init", "tracked") or len(fl.uv) == 0:
            continue
        keys = [(fl.map_id, int(p)) for p in fl.point_ids]
        new = np.array([k not in anchors for k in keys], bool)
        if new.any():
            depth = depth_of(fl.index)  # type: ignore[operator]
            diagonal = float(np.hypot(*depth.shape[:2]))
            u, v = nearest_pixels(fl.uv[new], depth.shape)
            z = depth[v, u]
            ok = np.isfinite(z) & (z > 0)
            pc = (np.c_[fl.uv[new], np.ones(int(new.sum()))] @ Kinv.T) * \
                np.where(ok, z, 0.0)[:, None]
            pw = pc @ poses[fl.index][:3, :3].T + poses[fl.index][:3, 3]
            fresh = [k for k, n in zip(keys, new, strict=True) if n]
            for k, p, good in zip(fresh, pw, ok, strict=True):
                anchors[k] = p if good else None
        if fl.event != "tracked":
            continue
        old = np.flatnonzero(~new)
        old = old[[anchors[keys[j]] is not None for j in old]] if len(old) else old
        if not len(old):
            continue
        pw = np.array([anchors[keys[j]] for j in old])
        T_cw = np.linalg.inv(poses[fl.index])
        pc = pw @ T_cw[:3, :3].T + T_cw[:3, 3]
        ok = pc[:, 2] > 0
        proj = (pc @ K.T)[:, :2] / np.where(ok, pc[:, 2], 1.0)[:, None]
        e = np.where(ok, np.linalg.norm(proj - fl.uv[old], axis=1), np.inf)
        idx = old
        errs.append(np.minimum(e, diagonal))
        costs.append(fl.cost[idx])
        chi2.append(fl.chi2[idx])
        frames.append(np.full(len(idx), fl.index, np.int64))
        feature.append(idx.astype(np.int64))
        point.append(point_key(fl.map_id, fl.point_ids[idx]))
        tmap = tags_of(fl.index) if tags_of is not None else None  # type: ignore[operator]
        if tmap is not None:
            u, v = nearest_pixels(fl.uv[idx], tmap.shape[:2])
            tags.append(tmap[v, u].astype(np.int64))
        else:
            tags.append(np.zeros(len(idx), np.int64))
    if not errs:
        return FeatureErrors(np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                             np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64),
                             np.zeros(0, np.int64))
    return FeatureErrors(np.concatenate(errs), np.concatenate(costs), np.concatenate(tags),
                         np.concatenate(frames), np.concatenate(chi2),
                         np.concatenate(feature), np.concatenate(point))


def point_key(map_id: int, point_ids: np.ndarray) -> np.ndarray:
    """One integer per (map, map point) of a run: map points are numbered per map."""
    return int(map_id) * 10_000_000 + np.asarray(point_ids, np.int64)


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
