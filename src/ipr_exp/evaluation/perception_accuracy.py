"""How good the perception function itself is, before its introspection is judged.

Pooled over every evaluated pixel of a split (ground truth valid and within
``max_depth_m``): end-point error (``epe``, px) over pixels the method estimates, bad-k
(share of pixels whose estimate is missing or off by more than k px: a missing estimate
is counted as bad, as Middlebury does), depth MAE (m) and the failure rate of the
paper's failure definition (|depth error| > ``threshold_m``, a missing estimate
counted as a failure).

Per image pair (``stereo_accuracy.csv``, :func:`disparity_metrics`): the same bad-k, mean
absolute disparity and depth error, and the share of ground-truth pixels estimated.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

#: table columns, in order
COLUMNS = ["method", "split", "epe", "bad_1", "bad_2", "bad_4", "depth_mae_m",
           "failure_rate", "valid_frac", "pixels"]


@dataclass
class AccuracyAccumulator:
    """Sums over frames of one method on one split; :meth:`row` gives the table row."""

    max_depth_m: float = 20.0
    threshold_m: float = 1.0
    n: int = 0
    n_valid: int = 0
    sum_epe: float = 0.0
    sum_depth: float = 0.0
    bad: dict[int, int] = field(default_factory=lambda: {1: 0, 2: 0, 4: 0})
    failures: int = 0

    def add(self, disp: np.ndarray, gt_depth: np.ndarray, fx_baseline: float) -> None:
        """One frame: estimated disparity (NaN where none) and ground-truth depth."""
        disp = np.asarray(disp, dtype=np.float64)
        gt = np.asarray(gt_depth, dtype=np.float64)
        if disp.shape != gt.shape:
            raise ValueError(f"perception accuracy: disparity {disp.shape} vs ground truth "
                             f"{gt.shape}")
        with np.errstate(invalid="ignore", divide="ignore"):
            ok = np.isfinite(gt) & (gt > 0) & (gt <= self.max_depth_m)
            gt_disp = fx_baseline / gt
            has = ok & np.isfinite(disp) & (disp > 0)
            err = np.abs(disp - gt_disp)
            depth_err = np.abs(fx_baseline / disp - gt)
        self.n += int(ok.sum())
        self.n_valid += int(has.sum())
        self.sum_epe += float(err[has].sum())
        self.sum_depth += float(depth_err[has].sum())
        for k in self.bad:
            self.bad[k] += int(ok.sum() - (has & (err <= k)).sum())
        self.failures += int(ok.sum() - (has & (depth_err <= self.threshold_m)).sum())

    def row(self, method: str, split: str) -> dict[str, float | str]:
        n, nv = max(self.n, 1), max(self.n_valid, 1)
        return {"method": method, "split": split,
                "epe": self.sum_epe / nv if self.n_valid else float("nan"),
                **{f"bad_{k}": v / n for k, v in self.bad.items()},
                "depth_mae_m": self.sum_depth / nv if self.n_valid else float("nan"),
                "failure_rate": self.failures / n, "valid_frac": self.n_valid / n,
                "pixels": float(self.n)}


def disparity_metrics(pred: np.ndarray, gt: np.ndarray,
                      depth_of: Callable[[np.ndarray], np.ndarray]) -> dict[str, float]:
    """Metrics of one pair; ``depth_of`` maps disparity to metric depth (the dataset's
    own rule, so Middlebury's ``doffs`` is honoured)."""
    if pred.shape != gt.shape:
        raise ValueError(f"disparity shapes differ: {pred.shape} vs {gt.shape}")
    has_gt = np.isfinite(gt) & (gt > 0)
    n = int(has_gt.sum())
    if n == 0:
        raise ValueError("no valid ground-truth disparity in this pair")
    valid = has_gt & np.isfinite(pred)
    err = np.abs(pred - gt)
    row = {f"bad_{k}": float(1.0 - (valid & (err <= k)).sum() / n) for k in (1, 2, 4)}
    row["mae_disp_px"] = float(err[valid].mean()) if valid.any() else math.nan
    dp, dg = depth_of(pred), depth_of(gt)
    ok = valid & np.isfinite(dp) & np.isfinite(dg)
    row["mae_depth_m"] = float(np.abs(dp - dg)[ok].mean()) if ok.any() else math.nan
    row["valid_frac"] = float(valid.sum() / n)
    return row


def f_error_metrics(split: str, f_depth: np.ndarray, gt: np.ndarray, max_depth_m: float,
                    threshold_m: float) -> dict[str, float]:
    """F's mean absolute depth error and failure rate (error over ``threshold_m``) on the
    pixels with ground truth within range, and the frame count, keyed ``<split>/...``."""
    ok = np.isfinite(gt) & (gt > 0) & (gt <= max_depth_m)
    err = np.abs(f_depth - gt)[ok]
    return {f"{split}/f_depth_mae_m": float(err.mean()),
            f"{split}/f_failure_rate": float((err > threshold_m).mean()),
            f"{split}/frames": float(len(gt))}


def method_means(df: pd.DataFrame, first: str) -> dict[str, float]:
    """Each method's mean of every per-pair metric of ``stereo_accuracy.csv``, as MLflow
    metrics: ``stereo_<metric>`` for the first method, ``stereo_<method>_<metric>`` else."""
    out: dict[str, float] = {}
    for name, g in df.groupby("method", sort=False):
        means = g.drop(columns=["method", "split", "sequence", "frame"]).mean(
            numeric_only=True)
        prefix = "stereo_" if name == first else f"stereo_{name}_"
        out.update({f"{prefix}{k}".replace("-", "_"): float(v)
                    for k, v in means.items() if np.isfinite(v)})
    return out

