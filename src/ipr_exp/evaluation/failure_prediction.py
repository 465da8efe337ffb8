"""Failure prediction: how well each method's error distribution predicts depth failures.

Per pixel (paper, "Failure Prediction Accuracy"): a failure is |depth error| > tau
(1.0 m) against ground truth; a method predicts failure where p(failure) > 0.5, with
p(failure) = ``dist.p_failure(tau)`` of its ErrorDistribution (for a Gaussian,
1 - erf(tau / (sqrt(2) sigma))). Precision, recall and F1 are macro averages over the two
classes {no failure, failure} with zero_division = 1 (scikit-learn), which is how the
paper's numbers were averaged (REFERENCE.md section 2): a method that never predicts
failure scores recall 0.5 and precision (2 - r) / 2, r the failure rate. NLL is the mean
negative log density of the observed error under the predicted distribution. All pixels
of a split are pooled. Evaluation code never special-cases a method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.metrics import precision_recall_fscore_support

from ipr_exp.contracts.distributions import ErrorDistribution
from ipr_exp.contracts.failure import FAILURE_THRESHOLD_M, MAX_DEPTH_M
from ipr_exp.contracts.ranges import Count, Fraction, Positive
from ipr_exp.evaluation.sparsification import (
    Sparsification,
    failure_auroc,
    sparsification,
)

METRIC_COLUMNS = ["method", "precision", "recall", "f1", "nll"]


@dataclass
class Reliability:
    """Observed failure frequency per bin of predicted p(failure)."""

    edges: np.ndarray
    predicted: np.ndarray   # mean p per bin (NaN if empty)
    observed: np.ndarray    # failure frequency per bin (NaN if empty)
    counts: np.ndarray


@dataclass
class Scored:
    """One method's row on one split: the table's metrics and the curves of its figures."""

    metrics: dict[str, float]
    sparsification: Sparsification
    reliability: Reliability


class FailurePrediction:
    """Per-pixel failure-prediction metrics; ``max_depth_m`` bounds the evaluated range.

    Pixels whose ground truth is invalid or farther than ``max_depth_m`` are out of range
    (blue in the qualitative figure) and not scored.
    """

    def __init__(self, threshold_m: Positive = FAILURE_THRESHOLD_M, p_threshold: Fraction = 0.5,
                 max_depth_m: Positive = MAX_DEPTH_M, reliability_bins: Count = 10) -> None:
        if threshold_m <= 0 or not 0 < p_threshold < 1 or max_depth_m <= 0:
            raise ValueError("failure_prediction: need threshold_m > 0, 0 < p_threshold < 1, "
                             "max_depth_m > 0")
        self.threshold_m, self.p_threshold = float(threshold_m), float(p_threshold)
        self.max_depth_m, self.reliability_bins = float(max_depth_m), int(reliability_bins)

    def in_range(self, gt_depth: np.ndarray, estimate: np.ndarray) -> np.ndarray:
        gt = np.asarray(gt_depth)
        with np.errstate(invalid="ignore"):
            return np.isfinite(gt) & (gt > 0) & (gt <= self.max_depth_m) & np.isfinite(estimate)

    def failure_rate(self, errors: np.ndarray) -> float:
        """Share of estimates that are failures (|error| > threshold_m)."""
        return float((np.abs(np.asarray(errors, dtype=np.float64)) > self.threshold_m).mean())

    def p_failure(self, dist: ErrorDistribution) -> np.ndarray:
        return np.asarray(dist.p_failure(self.threshold_m), dtype=np.float64)

    def metrics(self, errors: np.ndarray, dist: ErrorDistribution) -> dict[str, float]:
        """Macro precision / recall / F1 at p > p_threshold and the mean NLL."""
        e = np.asarray(errors, dtype=np.float64)
        if e.size == 0:
            raise ValueError("failure_prediction: no pixels in range to evaluate")
        if not np.isfinite(e).all():
            raise ValueError("failure_prediction: errors must be finite (mask first)")
        truth = np.abs(e) > self.threshold_m
        p = self.p_failure(dist)
        pred = p > self.p_threshold
        prec, rec, f1, _ = precision_recall_fscore_support(
            truth, pred, labels=[False, True], average="macro", zero_division=1)
        nll = np.asarray(dist.nll(e), dtype=np.float64)
        return {"precision": float(prec), "recall": float(rec), "f1": float(f1),
                "nll": float(np.mean(nll)), "failure_rate": float(truth.mean()),
                "predicted_failure_rate": float(pred.mean()), "pixels": float(e.size)}

    def score(self, estimate: np.ndarray, distribution: ErrorDistribution,
              gt_depth: np.ndarray) -> Scored:
        """Every number of a method's row, over the pixels in range: the metrics, AUSE /
        AURG (sparsification by the distribution's spread) and AUROC of p(failure)."""
        ok = self.in_range(gt_depth, estimate)
        dist = distribution.masked(ok)
        err = (estimate - gt_depth)[ok]
        m = self.metrics(err, dist)
        sp = sparsification(err, dist.spread())
        m.update(ause_m=sp.ause, aurg_m=sp.aurg,
                 auroc=failure_auroc(err, self.p_failure(dist), self.threshold_m))
        return Scored(m, sp, self.reliability(err, dist))

    def predicted_failures(self, estimate: np.ndarray, distribution: ErrorDistribution,
                           gt_depth: np.ndarray, frame: int) -> np.ndarray:
        """(H, W) where the method predicts a failure in one frame (False out of range)."""
        ok = self.in_range(gt_depth, estimate)
        in_frame = np.zeros_like(ok)
        in_frame[frame] = ok[frame]
        out = np.zeros(gt_depth.shape[1:], dtype=bool)
        out[ok[frame]] = self.p_failure(distribution.masked(in_frame)) > self.p_threshold
        return out

    def reliability(self, errors: np.ndarray, dist: ErrorDistribution) -> Reliability:
        truth = np.abs(np.asarray(errors)) > self.threshold_m
        p = np.broadcast_to(self.p_failure(dist), truth.shape)
        edges = np.linspace(0.0, 1.0, self.reliability_bins + 1)
        idx = np.clip(np.digitize(p, edges[1:-1]), 0, self.reliability_bins - 1)
        counts = np.bincount(idx, minlength=self.reliability_bins).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            pred = np.bincount(idx, weights=p, minlength=self.reliability_bins) / counts
            obs = np.bincount(idx, weights=truth.astype(float),
                              minlength=self.reliability_bins) / counts
        return Reliability(edges, pred, obs, counts)








