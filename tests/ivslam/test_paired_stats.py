"""Paired repeat statistics: an interval that finds a real shift and not an absent one."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ipr_exp.evaluation import paired_stats
from ipr_exp.report.slam_verdicts import slam_verdicts


def _runs(method: str, trans: np.ndarray, fails: np.ndarray) -> list[dict]:
    T, R = trans.shape
    return [{"method": method, "dataset": "challenging", "trajectory": f"t{t}", "repeat": r,
             "trans_rmse_m": trans[t, r], "rot_rmse_deg": 0.1 * trans[t, r],
             "evaluated_m": 100.0, "failures": fails[t, r], "distance_m": 120.0}
            for t in range(T) for r in range(R)]


def _noisy(seed: int, T: int = 4, R: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 0.5 + rng.uniform(0, 0.4, (1, R)) + rng.uniform(0, 0.3, (T, 1))


def test_a_constant_improvement_is_found_and_lies_in_its_interval() -> None:
    base = _noisy(0)
    fails = np.ones_like(base)
    per = pd.DataFrame(_runs("A", base, fails) + _runs("B", base - 0.1, fails))
    d = paired_stats.paired_differences(per, "B", "A", delta_m=10.0, n_boot=500, seed=1)
    assert d["trans_err_diff"] < 0
    assert d["trans_err_diff_ci_high"] < 0  # the pairing removes the run-to-run noise
    assert d["trans_err_diff_ci_low"] <= d["trans_err_diff"] <= d["trans_err_diff_ci_high"]
    assert d["failures_diff"] == 0 and paired_stats.spans_zero(d["failures_diff_ci_low"],
                                                                d["failures_diff_ci_high"])


def test_no_difference_spans_zero_and_one_repeat_has_no_interval() -> None:
    base = _noisy(2)
    other = base + np.random.default_rng(3).normal(0, 0.1, base.shape)
    fails = np.random.default_rng(4).integers(0, 3, base.shape).astype(float)
    per = pd.DataFrame(_runs("A", base, fails) + _runs("B", other, fails[:, ::-1]))
    d = paired_stats.paired_differences(per, "B", "A", delta_m=10.0, n_boot=500, seed=1)
    assert paired_stats.spans_zero(d["trans_err_diff_ci_low"], d["trans_err_diff_ci_high"])
    one = per[per["repeat"] == 0]
    d1 = paired_stats.paired_differences(one, "B", "A", delta_m=10.0, n_boot=50)
    assert np.isfinite(d1["trans_err_diff"]) and np.isnan(d1["trans_err_diff_ci_low"])
    again = paired_stats.paired_differences(per, "B", "A", delta_m=10.0, n_boot=500, seed=1)
    assert again == d  # seeded


def test_repeat_aggregate_weights_by_length_and_counts_per_pass() -> None:
    per = pd.DataFrame(_runs("A", np.full((2, 3), 0.5), np.ones((2, 3))))
    a = paired_stats.repeat_aggregate(per, 10.0)
    assert a["trans_err_pct"] == pytest.approx(5.0)
    assert a["failures"] == 2.0 and a["distance_m"] == 240.0 and a["mdbf_m"] == 120.0
    assert a["repeats"] == 3
    assert paired_stats.gain_captured(5.0, 4.5, 4.0) == pytest.approx(0.5)
    assert np.isnan(paired_stats.gain_captured(5.0, 4.5, 5.2))  # the oracle gains nothing


def test_report_says_no_significant_difference_when_the_interval_spans_zero() -> None:
    row = {"method": "IV-SLAM", "dataset": "easy", "repeats": 5, "gain_captured": 0.6}
    for stem in ("trans_err", "rot_err", "failures", "mdbf"):
        row |= {f"{stem}_diff": -0.1, f"{stem}_diff_ci_low": -0.3,
                f"{stem}_diff_ci_high": 0.2}
    lines = slam_verdicts(pd.DataFrame([row]))
    text = "\n".join(lines)
    assert "no significant difference" in text and "significantly" not in text
    assert "captures 60%" in text
    row["trans_err_diff_ci_high"] = -0.05
    text = "\n".join(slam_verdicts(pd.DataFrame([row])))
    assert "translation error -0.1 pp [-0.3, -0.05]: significantly better" in text


def test_a_lower_error_with_more_failures_is_not_called_better_tracking() -> None:
    row = {"method": "IV-SLAM", "dataset": "challenging", "repeats": 5,
           **{f"{m}_diff{s}": v for m in ("trans_err", "rot_err", "mdbf")
              for s, v in (("", -1.0), ("_ci_low", -2.0), ("_ci_high", -0.5))},
           "failures_diff": 0.8, "failures_diff_ci_low": 0.2, "failures_diff_ci_high": 1.4}
    text = "\n".join(slam_verdicts(pd.DataFrame([row])))
    assert "failures per pass +0.8 [+0.2, +1.4]: significantly worse" in text
    assert "not read as better tracking" in text
    row["failures_diff_ci_low"] = -0.1  # failures no longer significantly worse
    assert "not read as better tracking" not in "\n".join(slam_verdicts(pd.DataFrame([row])))


def test_report_says_when_the_oracle_row_is_absent() -> None:
    row = {"method": "IV-SLAM", "dataset": "challenging", "repeats": 5,
           **{f"{m}_diff{s}": 0.0 for m in ("trans_err", "rot_err", "failures", "mdbf")
              for s in ("", "_ci_low", "_ci_high")}}
    text = "\n".join(slam_verdicts(pd.DataFrame([row])))
    assert "No oracle row" in text and "reference poses" in text


def test_the_learned_share_is_read_against_the_pose_oracle_when_both_oracles_ran() -> None:
    """ORB-SLAM 10 %, IV-SLAM 8 %, pose oracle 6 %, map-point oracle 9.9 % (translation
    error over 20 m segments): the share is (10 - 8) / (10 - 6) = 0.5, not 2 / 0.1."""
    from ipr_exp.experiments.ivslam import slam_aggregate

    err = {"ORB-SLAM": 2.0, "IV-SLAM": 1.6, "IV-SLAM (pose oracle)": 1.2,
           "IV-SLAM (oracle cost)": 1.98}
    rows = [{"method": m, "dataset": "challenging", "trajectory": t, "repeat": r,
             "trans_rmse_m": e + 0.01 * ((r + k) % 3), "rot_rmse_deg": 1.0,
             "evaluated_m": 100.0, "failures": 0.0, "distance_m": 100.0, "frames_tracked": 50}
            for m, e in err.items() for k, t in enumerate(("a", "b")) for r in range(5)]
    agg = slam_aggregate(pd.DataFrame(rows), 20.0, 500, 0).set_index("method")
    assert agg.loc["IV-SLAM (pose oracle)", "trans_err_diff_ci_high"] < 0
    assert agg.loc["IV-SLAM", "gain_captured"] == pytest.approx(0.5, abs=0.02)
    assert agg["gain_captured"].drop("IV-SLAM").isna().all()
    text = "\n".join(slam_verdicts(agg.reset_index()))
    assert "captures 50% of the IV-SLAM (pose oracle) row's" in text
    # without the pose oracle the share falls back to the map-point oracle (which here
    # gains significantly too: 10 -> 9.9 %)
    less = slam_aggregate(pd.DataFrame([r for r in rows if "pose" not in r["method"]]),
                          20.0, 500, 0).set_index("method")
    assert less.loc["IV-SLAM", "gain_captured"] > 10
