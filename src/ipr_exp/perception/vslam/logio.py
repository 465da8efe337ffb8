"""Save and load a SLAM run's frame logs (one ``.npz`` per session), so the label and
evaluate stages read only what the perceive stage wrote."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ipr_exp.atomic_io import atomic_open
from ipr_exp.perception.vslam.records import FrameLog
from ipr_exp.safe_files import load_npz

EVENTS = ("init", "tracked", "lost", "skipped")
_RAGGED = ("uv", "chi2", "inlier", "n_seen", "cost", "point_ids")


def logs_to_arrays(logs: list[FrameLog], prefix: str = "") -> dict[str, np.ndarray]:
    """A run's frame logs as flat arrays (ragged fields concatenated, ``counts`` per frame)."""
    n = len(logs)
    T = np.full((n, 4, 4), np.nan)
    for i, fl in enumerate(logs):
        if fl.T_wc is not None:
            T[i] = fl.T_wc
    data = {
        "index": np.array([fl.index for fl in logs], int),
        "timestamp": np.array([fl.timestamp for fl in logs], float),
        "event": np.array([EVENTS.index(fl.event) for fl in logs], int),
        "map_id": np.array([fl.map_id for fl in logs], int),
        "keyframe": np.array([fl.keyframe for fl in logs], bool),
        "n_features": np.array([fl.n_features for fl in logs], int),
        "T_wc": T, "counts": np.array([len(fl.uv) for fl in logs], int),
    }
    for key in _RAGGED:
        parts = [getattr(fl, key) for fl in logs]
        data[key] = np.concatenate(parts) if parts else np.zeros(0)
    return {prefix + k: v for k, v in data.items()}


def logs_from_arrays(d: object, prefix: str = "") -> list[FrameLog]:
    """The inverse of :func:`logs_to_arrays` (``d``: a mapping such as an open ``.npz``)."""
    g = {k: d[prefix + k] for k in ("index", "timestamp", "event", "map_id", "keyframe",  # type: ignore[index]
                                    "n_features", "T_wc", "counts", *_RAGGED)}
    off = np.r_[0, np.cumsum(g["counts"])]
    logs = []
    for i in range(len(g["index"])):
        sl = slice(off[i], off[i + 1])
        T = g["T_wc"][i]
        fl = FrameLog(int(g["index"][i]), float(g["timestamp"][i]), EVENTS[int(g["event"][i])],
                      int(g["map_id"][i]), None if np.isnan(T).any() else T.copy(),
                      keyframe=bool(g["keyframe"][i]), n_features=int(g["n_features"][i]))
        fl.uv = g["uv"][sl].reshape(-1, 2)
        fl.chi2, fl.inlier = g["chi2"][sl], g["inlier"][sl].astype(bool)
        fl.n_seen, fl.cost = g["n_seen"][sl].astype(int), g["cost"][sl]
        fl.point_ids = g["point_ids"][sl].astype(int)
        logs.append(fl)
    return logs


def save_logs(path: Path, logs: list[FrameLog], failures: list[int],
              saved_maps: list[int]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {**logs_to_arrays(logs), "failures": np.array(failures, int),
            "saved_maps": np.array(saved_maps, int)}
    with atomic_open(path) as fh:
        np.savez_compressed(fh, **data)
    return path


def load_logs(path: Path) -> tuple[list[FrameLog], list[int], list[int]]:
    d = load_npz(path, "SLAM log")
    return logs_from_arrays(d), d["failures"].tolist(), d["saved_maps"].tolist()
