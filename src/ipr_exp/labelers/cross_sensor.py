"""Labeler L_F by consistency across sensors: SGBM against a supervisory depth sensor.

Autonomous supervision (paper, "Training Data Collection"): the reference depth comes
from the *supervisory* sensor, already registered into the left camera on disk
(``ipr_exp.data.registration.register_depth`` did the unproject / transform / project),
not from ground truth. Errors are per pixel ``estimated - reference``; labels are per
image patch, from the obstacle distances of F and of the reference (REFERENCE.md
section 4):

- both say obstacle: ``thr = max(tolerance_m, tolerance_frac * ref)``;
  ``ref - pred > thr`` -> FP (obstacle seen too close), ``pred - ref > thr`` -> FN
  (too far), else TP (a difference of exactly ``thr`` is still TP);
- only the reference says obstacle -> FN; only F does -> FP; neither -> TN.

NaN handling: NaN in F's depth means "no estimate" and can never make an obstacle (a
missed obstacle is exactly the FN failure); NaN in the reference means "no return".
A patch whose reference is valid on fewer than ``min_valid_frac`` of its pixels gets
no label (``UNKNOWN``), because the supervisory sensor cannot vouch for it.

Two labelers share the rule: :class:`CrossSensorLabeler` gives the per-patch labels
(IVOA), :class:`CrossSensorPixelLabeler` the per-pixel errors (IPr on the learned stereo
net).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from ipr_exp.contracts.ranges import Fraction, Positive
from ipr_exp.labelers.base import Labeler
from ipr_exp.perception.obstacles import ObstacleDetector, PatchGrid, check_depth

#: Class order of labels, classifier outputs and tables.
CLASSES: tuple[str, ...] = ("TP", "TN", "FP", "FN")
TP, TN, FP, FN = range(4)
UNKNOWN = -1


@dataclass
class PatchLabels:
    """Labels of one frame's patches and the obstacle distances they came from."""

    labels: np.ndarray       # (P,) int8 in CLASSES order, UNKNOWN where unlabelled
    pred_dist: np.ndarray    # (P,) float32 obstacle distance by F, NaN = no obstacle
    ref_dist: np.ndarray     # (P,) float32 obstacle distance by the reference
    ref_valid: np.ndarray    # (P,) float32 fraction of valid reference pixels


def tolerance(ref_dist: np.ndarray, tolerance_m: float = 0.5,
              tolerance_frac: float = 0.1) -> np.ndarray:
    """Half-width of the TP band per patch: max(tolerance_m, tolerance_frac * reference
    distance); a patch without a reference obstacle gets tolerance_m."""
    ref = np.asarray(ref_dist, dtype=np.float64)
    return np.maximum(tolerance_m, tolerance_frac * np.where(np.isfinite(ref), ref, 0.0))


def classify(pred_dist: np.ndarray, ref_dist: np.ndarray, tolerance_m: float = 0.5,
             tolerance_frac: float = 0.1) -> np.ndarray:
    """TP / TN / FP / FN from per-patch obstacle distances (NaN = no obstacle)."""
    pred_dist, ref_dist = np.asarray(pred_dist, float), np.asarray(ref_dist, float)
    p, r = np.isfinite(pred_dist), np.isfinite(ref_dist)
    out = np.full(pred_dist.shape, TN, dtype=np.int8)
    out[p & ~r] = FP
    out[~p & r] = FN
    both = p & r
    thr = tolerance(ref_dist, tolerance_m, tolerance_frac)
    diff = np.where(both, ref_dist - pred_dist, 0.0)
    out[both] = TP
    out[both & (diff > thr)] = FP
    out[both & (-diff > thr)] = FN
    return out


REFERENCES = ("supervisory", "depth")


def _check_reference(reference: str) -> str:
    if reference not in REFERENCES:
        raise ValueError(f"labeler.reference must be 'supervisory' or 'depth' (ground "
                         f"truth), got {reference!r}")
    return reference


class _CrossSensor(Labeler):
    """What both cross-sensor labelers share: the depth map they trust (a frame's
    ``supervisory`` sensor, or its ground-truth ``depth`` to measure label noise) and the
    signed per-pixel error against it."""

    def __init__(self, reference: str = "supervisory") -> None:
        self.reference = _check_reference(reference)

    def with_reference(self, reference: str) -> Any:
        """The same rule against another supervision (ground truth, to measure how noisy
        the supervisory labels are)."""
        other = copy.copy(self)
        other.reference = _check_reference(reference)
        return other

    @staticmethod
    def error_map(pred: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Signed per-pixel error ``pred - ref`` (NaN where either is invalid)."""
        pred = check_depth(pred, np.shape(ref), "estimated depth")
        ref = check_depth(ref, np.shape(ref), "reference depth")
        return pred - ref


class CrossSensorPixelLabeler(_CrossSensor):
    """Error samples per pixel: the signed depth error of F against the reference."""

    def error_samples(self, estimate: np.ndarray, supervision: np.ndarray,
                      **_: Any) -> np.ndarray:
        """``estimate - supervision`` per pixel (NaN where either is invalid)."""
        return self.error_map(estimate, supervision)


class CrossSensorLabeler(_CrossSensor):
    """Error samples per image patch: TP / TN / FP / FN from the obstacle distances of F
    and of the reference (beside the per-pixel error map of the shared rule)."""

    def __init__(self, reference: str = "supervisory", tolerance_m: Positive = 0.5,
                 tolerance_frac: Fraction = 0.1, min_valid_frac: Fraction = 0.5) -> None:
        super().__init__(reference)
        self.tolerance_m, self.tolerance_frac = float(tolerance_m), float(tolerance_frac)
        self.min_valid_frac = float(min_valid_frac)

    def error_samples(self, estimate: np.ndarray, supervision: np.ndarray, *,
                      K: np.ndarray, detector: ObstacleDetector,
                      grid: PatchGrid | None = None) -> PatchLabels:
        """Label every patch of one frame: F's depth ``estimate`` against the reference
        depth ``supervision`` (which defines the expected image size), seen by a camera
        ``K`` through the obstacle ``detector``'s patch ``grid``."""
        pred, ref = estimate, supervision
        ref = check_depth(ref, np.shape(ref), "reference depth")
        pred = check_depth(pred, ref.shape, "estimated depth")
        grid = grid or detector.patch_grid(ref.shape[1], ref.shape[0])
        if (grid.height, grid.width) != ref.shape:
            raise ValueError(f"patch grid is for {grid.width}x{grid.height} but the depth "
                             f"maps are {ref.shape[1]}x{ref.shape[0]}")
        pred_dist = detector.patch_distances(pred, K, grid)
        ref_dist = detector.patch_distances(ref, K, grid)
        valid = grid.windows(np.isfinite(ref)).mean(axis=1).astype(np.float32)
        labels = classify(pred_dist, ref_dist, self.tolerance_m, self.tolerance_frac)
        labels[valid < self.min_valid_frac] = UNKNOWN
        return PatchLabels(labels, pred_dist, ref_dist, valid)
