"""Paired repeat statistics for SLAM comparisons: is a method's difference to ORB-SLAM more
than the run-to-run noise of the tracker?

Single SLAM runs on the same session swing by factors of two with the start frame or the
sensor noise (trajectory sensitivity), so one run per method says little. Each method runs
R times per session under the same seeded perturbation (repeat r of every method sees the
same frames and noise), and the difference of the aggregate metric, method minus baseline,
gets a percentile bootstrap interval: each resample draws, within every trajectory, R
repeat indices with replacement and takes *both* methods' runs of those repeats (paired,
stratified by trajectory). The interval is conditional on the test sessions: it says
whether the difference stands out of the tracker's run-to-run noise on these sessions,
not how it would vary over other sessions.

Hand-written rather than ``scipy.stats.bootstrap``: that takes one statistic of aligned
samples, and ours is a ratio of sums (length-weighted RMSE, distance / failures) over a
stratified, paired resample.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

#: metrics the paired intervals cover (aggregate column -> name of its difference columns);
#: failures are counted per repeat (one pass over the sessions)
PAIRED_METRICS = {"trans_err_pct": "trans_err", "rot_err_deg_per_m": "rot_err",
                  "failures": "failures", "mdbf_m": "mdbf"}


def _aggregate(trans2l: np.ndarray, rot2l: np.ndarray, evaluated: np.ndarray,
               fails: np.ndarray, dist: np.ndarray, delta_m: float,
               repeats: int) -> np.ndarray:
    """The aggregate metrics of runs summed along the last axis: (..., 4) in
    PAIRED_METRICS order. Inputs are per-run rmse^2 * length and the run's totals."""
    ev = evaluated.sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.sqrt(trans2l.sum(-1) / ev)
        r = np.sqrt(rot2l.sum(-1) / ev)
    f = fails.sum(-1)
    d = dist.sum(-1)
    # MDBF: the distance of one pass (a lower bound) where no run failed
    mdbf = np.where(f > 0, d / np.maximum(f, 1), d / repeats)
    return np.stack([100.0 * t / delta_m, r / delta_m, f / repeats, mdbf], axis=-1)


def _run_arrays(runs: pd.DataFrame) -> tuple[np.ndarray, ...]:
    ok_t = np.isfinite(runs["trans_rmse_m"].to_numpy(float))
    ok_r = np.isfinite(runs["rot_rmse_deg"].to_numpy(float))
    ok = ok_t & ok_r
    L = np.where(ok, runs["evaluated_m"].to_numpy(float), 0.0)
    t = np.where(ok, runs["trans_rmse_m"].to_numpy(float), 0.0)
    r = np.where(ok, runs["rot_rmse_deg"].to_numpy(float), 0.0)
    return (t ** 2 * L, r ** 2 * L, L, runs["failures"].to_numpy(float),
            runs["distance_m"].to_numpy(float))


def _grid(per: pd.DataFrame, method: str, trajs: list[str], reps: list[int]) -> tuple[
        np.ndarray, ...]:
    """Per-run arrays of one method as (trajectory, repeat) grids (missing runs: zeros)."""
    sub = per[per["method"] == method].set_index(["trajectory", "repeat"])
    full = pd.MultiIndex.from_product([trajs, reps], names=["trajectory", "repeat"])
    sub = sub.reindex(full)
    # runs that are missing count as nothing; a run that never tracked keeps its NaN
    # failures and distance (undefined, see slam_metrics.never_tracked)
    missing = sub["method"].isna()
    for col in ("failures", "distance_m", "evaluated_m"):
        sub.loc[missing, col] = 0.0
    return tuple(a.reshape(len(trajs), len(reps)) for a in _run_arrays(sub.reset_index()))


def paired_differences(per: pd.DataFrame, method: str, baseline: str, delta_m: float,
                       n_boot: int = 2000, seed: int = 0,
                       level: float = 0.95) -> dict[str, float]:
    """Aggregate metric of ``method`` minus ``baseline`` over the runs of ``per`` (one
    dataset: columns trajectory, repeat, method and the per-trajectory metrics), with a
    percentile bootstrap interval over repeats, paired and stratified by trajectory.
    Keys: ``<name>_diff``, ``<name>_diff_ci_low``, ``<name>_diff_ci_high`` for the names
    of PAIRED_METRICS (e.g. ``trans_err_diff_ci_low``); the interval is NaN with fewer
    than two repeats."""
    trajs = list(dict.fromkeys(per["trajectory"]))
    reps = sorted({int(r) for r in per["repeat"]})
    R = len(reps)
    a = _grid(per, method, trajs, reps)
    b = _grid(per, baseline, trajs, reps)

    def stat(idx: np.ndarray | None) -> np.ndarray:
        def take(arrs: tuple[np.ndarray, ...]) -> list[np.ndarray]:
            if idx is None:
                return [x.reshape(*x.shape[:-2], -1) for x in arrs]
            # idx: (B, T, R) repeat draws per trajectory -> (B, T*R) runs
            rows = np.arange(len(trajs))[None, :, None]
            return [x[rows, idx].reshape(idx.shape[0], -1) for x in arrs]
        return (_aggregate(*take(a), delta_m=delta_m, repeats=R)
                - _aggregate(*take(b), delta_m=delta_m, repeats=R))

    point = stat(None)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, R, size=(n_boot, len(trajs), R))
    boot = stat(idx)
    alpha = (1.0 - level) / 2.0
    lo = np.full(point.shape, np.nan)
    hi = np.full(point.shape, np.nan)
    if R >= 2:  # one repeat has no run-to-run spread: no interval
        for k in range(point.shape[-1]):
            if not np.isfinite(point[k]):
                continue  # undefined (a run never tracked): no interval either
            col = boot[:, k][np.isfinite(boot[:, k])]
            if len(col):
                lo[k], hi[k] = np.quantile(col, [alpha, 1.0 - alpha])
    out: dict[str, float] = {}
    for k, name in enumerate(PAIRED_METRICS.values()):
        out[f"{name}_diff"] = float(point[k])
        out[f"{name}_diff_ci_low"] = float(lo[k])
        out[f"{name}_diff_ci_high"] = float(hi[k])
    return out


def spans_zero(lo: float, hi: float) -> bool:
    """Whether an interval leaves the sign of a difference open (NaN counts as open)."""
    return not (np.isfinite(lo) and np.isfinite(hi)) or (lo <= 0.0 <= hi)


def repeat_aggregate(per: pd.DataFrame, delta_m: float) -> dict[str, float]:
    """One method's aggregate over all its repeats: errors length-weighted over every run,
    failures and distance per repeat (one pass over the sessions), MDBF = total distance /
    total failures (the distance of one pass, a lower bound, when there was none); both
    undefined (NaN) when a run never tracked a frame, counted in ``never_tracked``."""
    R = max(per["repeat"].nunique(), 1)
    t2l, r2l, L, f, d = _run_arrays(per)
    agg = _aggregate(t2l, r2l, L, f, d, delta_m, R)
    never = int((per["frames_tracked"] == 0).sum()) if "frames_tracked" in per else 0
    return {"delta_m": float(delta_m), "repeats": int(R), "never_tracked": never,
            "trans_err_pct": float(agg[0]), "rot_err_deg_per_m": float(agg[1]),
            "failures": float(agg[2]), "distance_m": float(d.sum() / R),
            "mdbf_m": float(agg[3]),
            "evaluated_m": float(L.sum() / R)}


def gain_captured(baseline: float, method: float, oracle: float) -> float:
    """Share of the oracle's gain over the baseline that a method captures (NaN when the
    oracle gains nothing, so no share can be read)."""
    gain = baseline - oracle
    if not (np.isfinite(gain) and gain > 0 and np.isfinite(method)):
        return float("nan")
    return float((baseline - method) / gain)


def methods_present(per: pd.DataFrame, order: Sequence[str]) -> list[str]:
    """The methods of ``order`` that have runs in ``per``, in that order."""
    have = set(per["method"])
    return [m for m in order if m in have]
