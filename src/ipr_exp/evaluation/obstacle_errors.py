"""What depth introspection buys obstacle avoidance (the IVOA paper's point).

A patch of the left image is an obstacle for F when F's depth shows one within range
(``pred_dist`` finite). Errors at the task level, per patch, against a reference:

- a *false obstacle* is an F obstacle the reference contradicts (label FP: nothing there,
  or F sees it too close);
- a *missed obstacle* is a reference obstacle F does not report at the right distance
  (label FN: F sees nothing there, or sees it too far).

Acting on introspection with an operating point ``(drop_fp_at, flag_fn_at)``: an F
obstacle whose p(FP) >= ``drop_fp_at`` is dropped (so it can no longer be false, but a
real obstacle dropped is now missed); a patch where F sees no obstacle and p(FN) >=
``flag_fn_at`` is flagged as an obstacle (a real one is no longer missed; a flag on free
space is a false obstacle). The operating point is chosen on held-out frames of the
training sessions, against the supervisory labels, never on test sessions, under a stated
price: a missed obstacle costs ``missed_cost`` false ones (``ivoa.missed_obstacle_cost``),
since a missed obstacle drives the robot into something and a false one only stops it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ipr_exp.labelers.cross_sensor import FN, FP

#: Thresholds searched when choosing the operating point (1.0 + = never act).
GRID = tuple(np.round(np.arange(0.05, 1.0, 0.05), 2).tolist()) + (1.01,)


@dataclass(frozen=True)
class OperatingPoint:
    """Probability thresholds at which F's obstacle map is corrected, and the price of a
    missed obstacle (in false ones) they were chosen under."""

    drop_fp_at: float = 1.01
    flag_fn_at: float = 1.01
    missed_cost: float = 1.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def count_errors(labels: np.ndarray, pred_obstacle: np.ndarray, ref_obstacle: np.ndarray,
                 probs: np.ndarray | None = None, op: OperatingPoint | None = None
                 ) -> dict[str, int]:
    """False and missed obstacle patches, raw (``op`` None) or after acting on ``probs``."""
    labels = np.asarray(labels)
    known = labels >= 0
    labels, pred = labels[known], np.asarray(pred_obstacle, bool)[known]
    ref = np.asarray(ref_obstacle, bool)[known]
    if op is None or probs is None:
        return {"false_obstacles": int((labels == FP).sum()),
                "missed_obstacles": int((labels == FN).sum()), "patches": int(len(labels))}
    p = np.asarray(probs)[known]
    dropped = pred & (p[:, FP] >= op.drop_fp_at)
    kept = pred & ~dropped
    flagged = ~pred & (p[:, FN] >= op.flag_fn_at)
    false = int((kept & (labels == FP)).sum() + (flagged & ~ref).sum())
    # A reference obstacle is missed unless F keeps it at an acceptable (TP) or too-close
    # (FP, already counted as false) distance, or a flag covers it.
    covered = (kept & (labels != FN)) | flagged
    missed = int((ref & ~covered).sum())
    return {"false_obstacles": false, "missed_obstacles": missed, "patches": int(len(labels))}


def choose_operating_point(labels: np.ndarray, pred_obstacle: np.ndarray,
                           ref_obstacle: np.ndarray, probs: np.ndarray,
                           grid: tuple[float, ...] = GRID, missed_cost: float = 1.0
                           ) -> OperatingPoint:
    """The thresholds that minimise false + ``missed_cost`` x missed obstacles on the given
    (training) patches.

    The two actions touch disjoint patches (F obstacle / no F obstacle), so each threshold
    is chosen on its own; ties go to the more cautious (higher) threshold.
    """
    if not np.isfinite(missed_cost) or missed_cost < 1.0:
        raise ValueError(f"missed_cost must be a finite number >= 1 (a missed obstacle "
                         f"costs at least a false one), got {missed_cost}")
    best: dict[str, float] = {}
    for name in ("drop_fp_at", "flag_fn_at"):
        scores = []
        for t in grid:
            op = OperatingPoint(**{name: t})  # type: ignore[arg-type]
            e = count_errors(labels, pred_obstacle, ref_obstacle, probs, op)
            scores.append((e["false_obstacles"] + missed_cost * e["missed_obstacles"], -t))
        best[name] = -min(scores)[1]
    return OperatingPoint(**best, missed_cost=float(missed_cost))


def per_100m(count: int, distance_m: float) -> float:
    """Events per 100 m driven (NaN when no distance was driven)."""
    return 100.0 * count / distance_m if distance_m > 0 else float("nan")


def driven_m(poses: np.ndarray | None, frames: np.ndarray) -> float:
    """Distance driven over the scored frames, the denominator of errors per 100 m (NaN
    without poses)."""
    if poses is None or len(frames) < 2:
        return float("nan")
    xyz = np.asarray(poses)[np.asarray(frames, int), :3, 3]
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def error_rows(split: str, reference: str, labels: np.ndarray, pred_obstacle: np.ndarray,
               ref_obstacle: np.ndarray, probs: np.ndarray, op: OperatingPoint,
               distance_m: float, method: str = "SGBM") -> list[dict[str, Any]]:
    """``ivoa_obstacle_errors.csv`` rows of one split: F's obstacle map as it is, then
    after acting on I_F's probabilities at ``op``."""
    rows = []
    for name, counts in ((method, count_errors(labels, pred_obstacle, ref_obstacle)),
                         (f"{method} + introspection",
                          count_errors(labels, pred_obstacle, ref_obstacle, probs, op))):
        acted = name != method
        rows.append({
            "split": split, "reference": reference, "method": name,
            "false_obstacles": counts["false_obstacles"],
            "missed_obstacles": counts["missed_obstacles"],
            "false_per_100m": per_100m(counts["false_obstacles"], distance_m),
            "missed_per_100m": per_100m(counts["missed_obstacles"], distance_m),
            "errors_per_100m": per_100m(counts["false_obstacles"]
                                        + counts["missed_obstacles"], distance_m),
            "distance_m": distance_m, "patches": counts["patches"],
            "drop_fp_at": op.drop_fp_at if acted else float("nan"),
            "flag_fn_at": op.flag_fn_at if acted else float("nan"),
            "missed_cost": op.missed_cost if acted else float("nan")})
    return rows


__all__ = ["GRID", "OperatingPoint", "choose_operating_point", "count_errors", "driven_m",
           "error_rows", "per_100m"]
