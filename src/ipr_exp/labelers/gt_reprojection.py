"""The ground-truth labeler of SLAM features: each feature's true reprojection error, the
paper's "ground truth 3D coordinates of objects associated with each image feature" with the
reference poses. It is the oracle's label (the feature-ranking curves' error and the oracle
cost map's input) where a dataset has ground-truth depth; IV-SLAM's own labeler
(``spatiotemporal``) needs none."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ipr_exp.perception.vslam.costs import nearest_pixels
from ipr_exp.perception.vslam.records import FrameLog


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
