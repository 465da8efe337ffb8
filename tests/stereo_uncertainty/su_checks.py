"""Checks of the part's result files, shared by the end-to-end tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ipr_exp.evaluation.compute_cost import MIN_RUNS

ID_ROWS = ["IPr", "Ensemble", "Ensemble-Uncalib", "MCDropout", "MCDropout-Uncalib", "KG"]
OOD_ROWS = ["IPr", "IPr-Ensemble", "Ensemble", "Ensemble-Uncalib", "MCDropout",
            "MCDropout-Uncalib", "KG"]
FP_COLS = ["method", "precision", "recall", "f1", "nll"]
COST_COLS = ["method", "device", "time_ms", "time_ms_std", "memory_mb", "time_ratio_vs_ipr",
             "memory_ratio_vs_ipr"]


def check_results(results: Path, conformal: bool = True) -> None:
    """``conformal``: the run had calibration sessions (the simulator renders them; a
    user's dataset that names none gets no conformal table, and REPORT lists it as not
    produced)."""
    for stem, rows in (("failure_prediction_id", ID_ROWS), ("failure_prediction_ood", OOD_ROWS)):
        df = pd.read_csv(results / f"{stem}.csv")
        assert list(df.columns[:5]) == FP_COLS
        assert list(df["method"]) == rows
        vals = df[["precision", "recall", "f1"]].to_numpy()
        assert np.isfinite(vals).all() and (vals >= 0).all() and (vals <= 1).all()
        assert np.isfinite(df["nll"]).all()
        assert (results / f"{stem}.md").exists()
    cost = pd.read_csv(results / "compute_cost.csv")
    assert list(cost.columns[:7]) == COST_COLS
    assert list(cost["method"]) == ["IPr", "Ensemble", "MCDropout", "KG"]
    # every ratio is the row's figure over IPr's (not just IPr's own 1.0)
    np.testing.assert_allclose(cost["time_ratio_vs_ipr"],
                               cost["time_ms"] / cost.loc[0, "time_ms"], rtol=1e-9)
    np.testing.assert_allclose(cost["memory_ratio_vs_ipr"],
                               cost["memory_mb"] / cost.loc[0, "memory_mb"], rtol=1e-9)
    # one run count for the whole table, at least the floor (profile=fast times 10)
    assert cost["runs"].nunique() == 1 and cost["runs"].iloc[0] >= MIN_RUNS
    assert (cost["total_time_ms"] > 0).all()
    # every extra is timed on its own, the same way (no difference of two medians)
    assert (cost["time_ms"] > 0).all(), cost
    sampling = cost["method"].isin(["Ensemble", "MCDropout"])
    # a sampling baseline is measured in the faster of its two forms, and says which
    assert set(cost.loc[sampling, "form"]) <= {"batched", "sequential"}
    assert (cost.loc[~sampling, "form"] == "-").all()
    assert (cost.loc[sampling, "other_form_total_time_ms"]
            >= cost.loc[sampling, "total_time_ms"]).all(), cost
    assert (cost["perception_time_ms"] > 0).all() and cost["perception_time_ms"].nunique() == 1
    # tensor peaks are exact and deterministic: 2 more batched passes of the stereo net
    # allocate more than one pass of the small introspection net
    assert (cost["memory_mb"] > 0).all()
    assert (cost.loc[sampling, "memory_ratio_vs_ipr"] > 1.0).all(), cost
    # the total includes F's pass: more than the extra for every method
    assert (cost["total_time_ms"] > cost["time_ms"]).all(), cost
    assert (cost["total_memory_mb"] >= cost["memory_mb"]).all(), cost
    assert np.isfinite(cost["total_memory_rss_mb"]).all()  # CPU: the resident-set figure too
    if conformal:
        check_conformal(results)
    else:
        assert not (results / "conformal_coverage.csv").exists()
        assert "`conformal_coverage`" in (results / "REPORT.md").read_text()  # not produced
    for png in ("failure_reliability.png", "failure_qualitative.png", "compute_cost.png",
                *(("conformal_coverage.png", "conformal_aci.png") if conformal else ())):
        assert (results / png).stat().st_size > 1000, png
    report = (results / "REPORT.md").read_text()
    for text in ("failure_prediction_id.csv", "compute_cost.csv", "failure_qualitative.png",
                 *(("conformal_coverage.csv", "error bounds with a coverage guarantee")
                   if conformal else ())):
        assert text in report


def check_conformal(results: Path) -> None:
    """The coverage table of the fast run: every row of both splits at every level, by
    split-conformal and ACI, calibrated on the 12 frames of the fast profile's one
    calibration session (too few for 95 %: those intervals are infinite)."""
    df = pd.read_csv(results / "conformal_coverage.csv")
    for split, rows in (("ID", ID_ROWS), ("OOD", OOD_ROWS)):
        got = df[df["split"] == split]
        assert list(dict.fromkeys(got["method"])) == [*rows, "Constant width"], got
        assert len(got) == (len(rows) + 1) * 3 * 2
    assert (df["calibration_frames"] == 12).all()
    finite = df[df["level"] < 0.95]
    assert np.isfinite(finite["width_m"]).all() and (finite["width_m"] > 0).all()
    assert finite["coverage"].between(0, 1).all() and (finite["infinite_frames"] == 0).all()
    split95 = df[(df["level"] == 0.95) & (df["procedure"] == "split")]
    assert (split95["coverage"] == 1.0).all() and (split95["width_m"] == np.inf).all()
    assert (split95["infinite_frames"] == split95["frames"]).all()
    # a wider nominal level never gives a narrower split-conformal interval
    for _, g in df[df["procedure"] == "split"].groupby(["method", "split"]):
        assert g.sort_values("level")["width_m"].is_monotonic_increasing, g
    aci = df[df["procedure"] == "ACI"]
    assert (aci["aci_bound"] > 0).all() and df.loc[df["procedure"] == "split",
                                                   "aci_bound"].isna().all()


def check_method_comparisons(results: Path) -> None:
    """What the fast data supports comparing (issue 28, item 5): a sampling baseline's
    sigma_h, NLL-fitted on training frames, gives a lower test NLL than the fixed 0.1 m of
    its uncalibrated row on every split (0.1 m is far below F's errors of about a metre)."""
    for stem in ("failure_prediction_id", "failure_prediction_ood"):
        nll = pd.read_csv(results / f"{stem}.csv").set_index("method")["nll"]
        for base in ("Ensemble", "MCDropout"):
            assert nll[base] < nll[f"{base}-Uncalib"], (stem, base, nll.to_dict())

