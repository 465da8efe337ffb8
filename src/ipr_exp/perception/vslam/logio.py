"""Save and load a SLAM run's frame logs (one ``.npz`` per session), so the label and
evaluate stages read only what the perceive stage wrote."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ipr_exp.atomic_io import atomic_open
from ipr_exp.perception.vslam.tracker import FrameLog

EVENTS = ("init", "tracked", "lost", "skipped")
_RAGGED = ("uv", "chi2", "inlier", "n_seen", "cost", "point_ids")


def save_logs(path: Path, logs: list[FrameLog], failures: list[int],
              saved_maps: list[int]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(logs)
    T = np.full((n, 4, 4), np.nan)
    for i, fl in enumerate(logs):
        if fl.T_wc is not None:
            T[i] = fl.T_wc
    counts = np.array([len(fl.uv) for fl in logs], int)
    data = {
        "index": np.array([fl.index for fl in logs], int),
        "timestamp": np.array([fl.timestamp for fl in logs], float),
        "event": np.array([EVENTS.index(fl.event) for fl in logs], int),
        "map_id": np.array([fl.map_id for fl in logs], int),
        "keyframe": np.array([fl.keyframe for fl in logs], bool),
        "n_features": np.array([fl.n_features for fl in logs], int),
        "T_wc": T, "counts": counts,
        "failures": np.array(failures, int), "saved_maps": np.array(saved_maps, int),
    }
    for key in _RAGGED:
        parts = [getattr(fl, key) for fl in logs]
        data[key] = np.concatenate(parts) if parts else np.zeros(0)
    with atomic_open(path) as fh:
        np.savez_compressed(fh, **data)
    return path


def load_logs(path: Path) -> tuple[list[FrameLog], list[int], list[int]]:
    d = np.load(path)
    off = np.r_[0, np.cumsum(d["counts"])]
    logs = []
    for i in range(len(d["index"])):
        sl = slice(off[i], off[i + 1])
        T = d["T_wc"][i]
        fl = FrameLog(int(d["index"][i]), float(d["timestamp"][i]), EVENTS[int(d["event"][i])],
                      int(d["map_id"][i]), None if np.isnan(T).any() else T.copy(),
                      keyframe=bool(d["keyframe"][i]), n_features=int(d["n_features"][i]))
        fl.uv = d["uv"][sl].reshape(-1, 2)
        fl.chi2, fl.inlier = d["chi2"][sl], d["inlier"][sl].astype(bool)
        fl.n_seen, fl.cost = d["n_seen"][sl].astype(int), d["cost"][sl]
        fl.point_ids = d["point_ids"][sl].astype(int)
        logs.append(fl)
    return logs, d["failures"].tolist(), d["saved_maps"].tolist()
