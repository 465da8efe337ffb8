"""The oracle cost map: what IV-SLAM gains when every feature's cost is its *true* error.

No predictor knows this; it measures the headroom a perfect introspection function could
take with IV-SLAM's consumer (REFERENCE.md s3: Huber threshold theta_max (1 - c) / (1 + c)).
The cost of a feature is its ground-truth reprojection error in an ORB-SLAM run of the same
frames (``labelers.gt_reprojection``: against its map point's true position),
through a fixed monotone map to [0, 1] whose two knots are quantiles of the training
sessions' errors (chosen on training sessions only). A map point's first scored observation
has no error of its own (it anchors the point); it gets the median cost of the point's later
observations, so a point that a reflection placed at a wrong depth is distrusted from the
start. The front end extracts the same keypoints from the same images whatever the cost
(unless ``introspection_aware``), so the IV-SLAM run reads each feature's oracle cost at its
own pixel; features the ORB-SLAM run never matched (new points at keyframes) cost 0.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors, point_key
from ipr_exp.perception.vslam.costs import nearest_pixels
from ipr_exp.perception.vslam.records import FrameLog


@dataclass(frozen=True)
class OracleScale:
    """c = clip((e - low_px) / (high_px - low_px), 0, 1): the error-to-cost map."""

    low_px: float
    high_px: float
    low_quantile: float = 0.5
    high_quantile: float = 0.9
    features: int = 0

    def __call__(self, errors: np.ndarray) -> np.ndarray:
        span = max(self.high_px - self.low_px, 1e-9)
        return np.clip((np.asarray(errors, float) - self.low_px) / span, 0.0, 1.0)

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(asdict(self), indent=2, sort_keys=True) + "\n")
        return path

    @classmethod
    def load(cls, path: Path) -> OracleScale:
        try:
            return cls(**json.loads(Path(path).read_text()))
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"{path}: not an oracle cost scale ({exc}); rerun the ivslam "
                             "train stage") from exc


def fit_scale(errors: np.ndarray, low_quantile: float, high_quantile: float) -> OracleScale:
    """The map's knots from the training sessions' ground-truth feature errors."""
    e = np.asarray(errors, float)
    e = e[np.isfinite(e)]
    if not len(e):
        raise ValueError("oracle cost: no scored training feature (no ground-truth depth, or "
                         "SLAM tracked no frame); set ivslam.oracle.enabled=false")
    lo, hi = np.quantile(e, [low_quantile, high_quantile])
    return OracleScale(float(lo), float(hi), float(low_quantile), float(high_quantile), len(e))


class OracleCostMap:
    """Per-frame cost maps of one run's features (sparse: a feature's pixel holds its cost,
    the rest 0), read by ``StereoSlam`` through ``frame_cost(index, left)``."""

    def __init__(self, per_frame: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]],
                 shape: tuple[int, int]) -> None:
        self._frames = per_frame
        self._shape = shape

    def frame_cost(self, index: int, left: np.ndarray) -> np.ndarray:
        cmap = np.zeros(left.shape[:2] if left is not None else self._shape, np.float32)
        if index in self._frames:
            u, v, c = self._frames[index]
            np.maximum.at(cmap, (v, u), c.astype(np.float32))
        return cmap

    def __call__(self, left: np.ndarray) -> np.ndarray:
        raise TypeError("OracleCostMap needs the frame index: StereoSlam calls frame_cost")

    @property
    def frames(self) -> int:
        return len(self._frames)


def oracle_costmap(logs: list[FrameLog], poses: np.ndarray,
                   depth_of: Callable[[int], np.ndarray], K: np.ndarray,
                   scale: OracleScale, shape: tuple[int, int]) -> OracleCostMap:
    """The oracle cost map of an ORB-SLAM run's features (see the module docstring)."""
    fe = gt_reprojection_errors(logs, poses, depth_of, K)
    cost = scale(fe.errors)
    scored: dict[tuple[int, int], float] = {}
    point_cost: dict[int, list[float]] = {}
    for f, j, p, c in zip(fe.frames, fe.feature, fe.point, cost, strict=True):
        scored[(int(f), int(j))] = float(c)
        point_cost.setdefault(int(p), []).append(float(c))
    median = {p: float(np.median(v)) for p, v in point_cost.items()}
    per_frame: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for fl in logs:
        if fl.event not in ("init", "tracked") or len(fl.uv) == 0:
            continue
        keys = point_key(fl.map_id, fl.point_ids)
        c = np.array([scored.get((fl.index, j), median.get(int(k), 0.0))
                      for j, k in enumerate(keys)], float)
        u, v = nearest_pixels(fl.uv, shape)
        per_frame[fl.index] = (u, v, c)
    return OracleCostMap(per_frame, shape)
