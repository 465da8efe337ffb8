"""The paper's claims as paired differences across seeds, each with a verdict.

A claim compares two metrics of the same seed (IPr's ID NLL and the Ensemble's: same data,
same F), or one metric with a stated bound (the Ensemble's extra time over IPr's > 15x).
Its estimate is the mean of the per-seed differences and its interval a Student-t interval
across seeds (seeds are the independent unit: each has its own sessions, F and
introspection function). The verdict reads the interval, never the mean alone:

- ``holds``: the interval lies on the claimed side of 0 (inside the margin for a parity
  claim);
- ``does not hold``: it lies on the other side (outside the margin);
- ``inconclusive``: it spans 0, or there are fewer than two seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HOLDS, FAILS, INCONCLUSIVE = "holds", "does not hold", "inconclusive"


@dataclass(frozen=True)
class Claim:
    """``a - b`` (or ``a - bound``) is claimed ``less`` than 0, ``greater`` than 0, or
    within ``margin`` of 0 x |b| (``parity``)."""

    text: str
    paper: str
    a: str
    b: str | None = None
    bound: float = 0.0
    direction: str = "less"  # less | greater | parity
    margin: float = 0.1      # parity only: the tolerated |a - b| as a share of |b|


#: The paper's claims, in the metric names of :mod:`ipr_exp.replicates.metrics`.
CLAIMS: tuple[Claim, ...] = (
    Claim("IPr's NLL is lower than the Ensemble's (ID)", "-0.872 vs -0.818",
          "stereo/ID/IPr/nll", "stereo/ID/Ensemble/nll"),
    Claim("IPr's NLL is lower than MC-Dropout's (ID)", "-0.872 vs -0.785",
          "stereo/ID/IPr/nll", "stereo/ID/MCDropout/nll"),
    Claim("IPr's NLL is lower than the Ensemble's (OOD)", "-0.806 vs -0.770",
          "stereo/OOD/IPr/nll", "stereo/OOD/Ensemble/nll"),
    Claim("IPr's NLL is lower than MC-Dropout's (OOD)", "-0.806 vs -0.750",
          "stereo/OOD/IPr/nll", "stereo/OOD/MCDropout/nll"),
    Claim("IPr-Ensemble's NLL is lower than IPr's (OOD)", "-0.808 vs -0.806",
          "stereo/OOD/IPr-Ensemble/nll", "stereo/OOD/IPr/nll"),
    Claim("IPr's failure F1 is higher than MC-Dropout's (ID)", "0.687 vs 0.626",
          "stereo/ID/IPr/f1", "stereo/ID/MCDropout/f1", direction="greater"),
    Claim("The Ensemble's extra time is over 15x IPr's", "244.85 vs 16.70 ms (14.7x)",
          "cost/Ensemble/time_ratio_vs_ipr", bound=15.0, direction="greater"),
    Claim("MC-Dropout's extra time is over 15x IPr's", "244.80 vs 16.70 ms (14.7x)",
          "cost/MCDropout/time_ratio_vs_ipr", bound=15.0, direction="greater"),
    Claim("Acting on IVOA's introspection cuts false obstacles (ID)", "fewer false obstacles",
          "ivoa_errors/ID/SGBM + introspection/false_per_100m",
          "ivoa_errors/ID/SGBM/false_per_100m"),
    Claim("Acting on IVOA's introspection cuts false obstacles (OOD)", "fewer false obstacles",
          "ivoa_errors/OOD/SGBM + introspection/false_per_100m",
          "ivoa_errors/OOD/SGBM/false_per_100m"),
    Claim("Acting on IVOA's introspection cuts missed obstacles (ID)", "fewer missed obstacles",
          "ivoa_errors/ID/SGBM + introspection/missed_per_100m",
          "ivoa_errors/ID/SGBM/missed_per_100m"),
    Claim("Acting on IVOA's introspection cuts missed obstacles (OOD)",
          "fewer missed obstacles",
          "ivoa_errors/OOD/SGBM + introspection/missed_per_100m",
          "ivoa_errors/OOD/SGBM/missed_per_100m"),
    Claim("IV-SLAM's translation error is lower than ORB-SLAM's (challenging)",
          "12.25 vs 18.20 % (-35 %)", "slam/challenging/IV-SLAM/trans_err_pct",
          "slam/challenging/ORB-SLAM/trans_err_pct"),
    Claim("IV-SLAM's mean distance between failures is longer (challenging)",
          "450.4 vs 312.7 m (+70 %)", "slam/challenging/IV-SLAM/mdbf_m",
          "slam/challenging/ORB-SLAM/mdbf_m", direction="greater"),
    Claim("IV-SLAM equals ORB-SLAM on easy data (translation error within 10 %)",
          "0.77 vs 0.77 % (KITTI)", "slam/easy/IV-SLAM/trans_err_pct",
          "slam/easy/ORB-SLAM/trans_err_pct", direction="parity"),
)


def t_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and two-sided Student-t interval of ``values`` (NaNs dropped); the interval is
    NaN with fewer than two values."""
    from scipy.stats import t

    if not 0.0 < level < 1.0:
        raise ValueError(f"replicates.level must lie in (0, 1), got {level}")
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not len(v):
        return float("nan"), float("nan"), float("nan")
    mean = float(v.mean())
    if len(v) < 2:
        return mean, float("nan"), float("nan")
    half = float(t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return mean, mean - half, mean + half


def verdict(claim: Claim, low: float, high: float, scale: float = float("nan")) -> str:
    """What the interval [low, high] of ``a - b`` says about ``claim`` (``scale``: |b|'s
    mean, the parity margin's unit)."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return INCONCLUSIVE
    if claim.direction == "less":
        return HOLDS if high < 0 else FAILS if low > 0 else INCONCLUSIVE
    if claim.direction == "greater":
        return HOLDS if low > 0 else FAILS if high < 0 else INCONCLUSIVE
    if claim.direction == "parity":
        m = claim.margin * abs(scale) if math.isfinite(scale) else float("nan")
        if not math.isfinite(m):
            return INCONCLUSIVE
        if -m <= low and high <= m:
            return HOLDS
        return FAILS if low > m or high < -m else INCONCLUSIVE
    raise ValueError(f"claim direction must be less, greater or parity: {claim.direction}")


__all__ = ["CLAIMS", "FAILS", "HOLDS", "INCONCLUSIVE", "Claim", "t_interval", "verdict"]
