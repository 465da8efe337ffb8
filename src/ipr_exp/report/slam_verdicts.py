"""The sentences REPORT.md puts under ``slam_aggregate``: what the paired intervals allow
one to say about IV-SLAM against ORB-SLAM, and how much of the oracle's gain the learned
cost takes.

A difference is called a result only when its 95 % paired bootstrap interval over the
repeats excludes 0; otherwise the report says "no significant difference", whatever the
point estimate.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ipr_exp.contracts.slam_methods import ORACLES, headroom_oracle

#: (difference column stem, what it is, unit, lower is better)
_METRICS = [("trans_err", "translation error", "pp", True),
            ("rot_err", "rotation error", "deg/m", True),
            ("failures", "failures per pass", "", True),
            ("mdbf", "MDBF", "m", False)]


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:+.3g}"


def _verdict(diff: float, lo: float, hi: float, lower_better: bool) -> str:
    if not np.isfinite(diff):
        return "undefined (a run never tracked a frame)"
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0.0 <= hi:
        return "no significant difference"
    better = (hi < 0) == lower_better
    return "significantly better" if better else "significantly worse"


def _headroom(agg: pd.DataFrame, dataset: str) -> str | None:
    return headroom_oracle(agg.loc[agg["dataset"] == dataset, "method"])


def _oracle_gains_nothing(agg: pd.DataFrame, dataset: str) -> bool:
    oracle = _headroom(agg, dataset)
    o = agg[(agg["dataset"] == dataset) & (agg["method"] == oracle)]
    return len(o) == 1 and not float(o["trans_err_diff_ci_high"].iloc[0]) < 0


def slam_verdicts(agg: pd.DataFrame) -> list[str]:
    """Markdown lines, one bullet per (dataset, IV-SLAM variant)."""
    if not {"method", "dataset", "trans_err_diff"} <= set(agg.columns):
        return []
    lines: list[str] = []
    for _, row in agg.iterrows():
        if not np.isfinite(float(row.get("trans_err_diff", np.nan))):
            continue
        parts = []
        for stem, what, unit, lower in _METRICS:
            d, lo, hi = (float(row.get(f"{stem}_diff{s}", np.nan))
                         for s in ("", "_ci_low", "_ci_high"))
            parts.append(f"{what} {_fmt(d)}{(' ' + unit) if unit else ''} "
                         f"[{_fmt(lo)}, {_fmt(hi)}]: {_verdict(d, lo, hi, lower)}")
        reps = int(row["repeats"]) if np.isfinite(float(row.get("repeats", np.nan))) else 0
        line = (f"- `{row['dataset']}`, {row['method']} - ORB-SLAM over {reps} paired "
                f"repeats (95 % bootstrap interval): " + "; ".join(parts) + ".")
        if (_verdict(*(float(row.get(f"trans_err_diff{x}", np.nan))
                       for x in ("", "_ci_low", "_ci_high")), True) == "significantly better"
                and _verdict(*(float(row.get(f"failures_diff{x}", np.nan))
                               for x in ("", "_ci_low", "_ci_high")), True)
                == "significantly worse"):
            # RPE is over tracked sub-trajectories: a failure cuts its worst stretch out
            line += (" It also fails more often, and the translation error is measured over "
                     "the tracked sub-trajectories only (a failure drops the stretch that "
                     "caused it), so this is not read as better tracking.")
        share = float(row.get("gain_captured", np.nan))
        if np.isfinite(share):
            line += (f" The learned cost captures {100 * share:.0f}% of the "
                     f"{_headroom(agg, row['dataset'])} row's translation-error gain.")
        elif row["method"] == "IV-SLAM" and _oracle_gains_nothing(agg, row["dataset"]):
            line += (f" The {_headroom(agg, row['dataset'])} row gains no significant "
                     "translation error here, so no share of its gain is read.")
        lines.append(line)
    if not lines:
        return []
    if not set(ORACLES) & set(agg["method"]):
        lines.append("- No oracle row: the pose oracle needs reference poses "
                     "(`ivslam.pose_oracle.enabled`), the map-point oracle "
                     "(`IV-SLAM (oracle cost)`, `ivslam.oracle.enabled`) ground-truth depth.")
    if len({int(r) for r in agg["repeats"].dropna()}) and int(agg["repeats"].max()) < 2:
        lines.append("- One repeat only: the intervals are those of a single run and say "
                     "nothing of the tracker's run-to-run noise (set ivslam.repeats.count).")
    return ["Paired differences to ORB-SLAM (a method minus ORB-SLAM; lower is better except "
            "MDBF):", "", *lines, ""]
