"""Which result tables measure nothing, said at the top of REPORT.md.

A table filled with numbers is not a result: when the perception function fails almost
everywhere (or nowhere), predicting "failure" everywhere (or nowhere) scores well; when
IV-SLAM's rows equal ORB-SLAM's, the cost map changed no threshold. These checks read
only the result tables, so they hold for any dataset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

#: a perception function whose failure rate is outside this range leaves nothing to predict
FAILURE_RATE_RANGE = (0.02, 0.5)
#: class F1 under this: the classifier does not find that class
MIN_CLASS_F1 = 0.1
#: untagged, textured, in-range pixels: a matcher that works gets at most this bad-2
MAX_UNTAGGED_BAD2 = 0.10


def _read(results_dir: Path, stem: str) -> pd.DataFrame | None:
    p = results_dir / f"{stem}.csv"
    return pd.read_csv(p) if p.is_file() else None


def degenerate_notes(results_dir: Path) -> list[str]:
    """One sentence per table that cannot show what it is meant to show."""
    recorded = recorded_degenerate(results_dir)
    notes: list[str] = [f"`{stem}` is degenerate: {'; '.join(r)}."
                        for stem, r in sorted(recorded.items())]
    lo, hi = FAILURE_RATE_RANGE
    for stem, split in (("failure_prediction_id", "ID"), ("failure_prediction_ood", "OOD")):
        df = _read(results_dir, stem)
        if df is None or "failure_rate" not in df or stem in recorded:
            continue
        r = float(df["failure_rate"].median())
        if not lo <= r <= hi:
            notes.append(f"`{stem}` is degenerate: the learned stereo net fails on "
                         f"{100 * r:.1f}% of the evaluated {split} pixels (a meaningful "
                         f"range is {100 * lo:.0f}-{100 * hi:.0f}%), so predicting "
                         "failure everywhere or nowhere scores well.")
        if "predicted_failure_rate" in df:
            const = df[df["predicted_failure_rate"].isin([0.0, 1.0])]["method"].tolist()
            if const:
                everywhere = df[df["predicted_failure_rate"] == 1.0]["method"].tolist()
                cause = _sigma_h_cause(results_dir, everywhere)
                notes.append(f"`{stem}`: {', '.join(const)} predict(s) one constant class "
                             f"(no pixel or every pixel a failure){cause}.")
    slam = _read(results_dir, "slam_aggregate")
    if slam is not None and {"method", "dataset"} <= set(slam.columns):
        cols = [c for c in ("trans_err_pct", "rot_err_deg_per_m", "failures", "mdbf_m")
                if c in slam]
        for dataset, g in slam.groupby("dataset", sort=False):
            rows = {m: r for m, r in zip(g["method"], g[cols].to_numpy(float), strict=True)}
            a, b = rows.get("IV-SLAM"), rows.get("ORB-SLAM")
            never = float(g["never_tracked"].fillna(0).sum()) if "never_tracked" in g else 0
            # runs that never tracked are named by the evaluate stage, as their own cause
            if a is not None and b is not None and not never and np.allclose(
                    a, b, equal_nan=True):
                notes.append(f"`slam_aggregate` ({dataset}): IV-SLAM equals ORB-SLAM; the "
                             "cost map changed no Huber threshold that mattered.")
    ivoa = _read(results_dir, "ivoa_classification")
    if ivoa is not None and {"class", "f1", "split"} <= set(ivoa.columns):
        ref = ivoa[ivoa.get("reference", "ground_truth") == "ground_truth"] \
            if "reference" in ivoa else ivoa
        for (split, cls), g in ref.groupby(["split", "class"], sort=False):
            if cls in ("FP", "FN") and float(g["f1"].iloc[0]) < MIN_CLASS_F1:
                rank = ""
                if "ap" in g and "support" in g:
                    total = float(ref.loc[(ref["split"] == split) & (ref["class"] != "macro avg"),
                                          "support"].sum())
                    rank = (f" (its probability ranks them at AP {float(g['ap'].iloc[0]):.2f} "
                            f"against a prevalence of {float(g['support'].iloc[0]) / total:.3f})"
                            if total else "")
                notes.append(f"`ivoa_classification` ({split}): class {cls} F1 "
                             f"{float(g['f1'].iloc[0]):.2f}; the classifier does not find "
                             f"it{rank}.")
    hce = _read(results_dir, "hard_case_effects")
    if hce is not None and len(hce):
        ref = hce[(hce["tag"] == "untagged_textured") & (hce["metric"] == "bad_2")]
        for r in ref.itertuples():
            if float(r.error_in_tag) > MAX_UNTAGGED_BAD2:
                notes.append(f"`hard_case_effects`: {r.perception} has bad-2 "
                             f"{float(r.error_in_tag):.2f} on untagged, textured pixels "
                             f"({r.split}): it does not work where nothing hard is in view, "
                             "so its hard-case ratios say little.")
    return notes


#: a Gaussian error distribution puts p(|error| > threshold) over 0.5 at every pixel once
#: its sigma exceeds this many thresholds: 1 / (sqrt(2) erfinv(0.5))
SIGMA_ALL_FAILURES = 1.4826


def _sigma_h_cause(results_dir: Path, methods: list[str]) -> str:
    """Why a calibrated Gaussian baseline predicts failure everywhere, when its fitted
    sigma_h (the learned-stereo part's metrics) says it; empty otherwise."""
    import json

    path = results_dir / "stereo_uncertainty_metrics.json"
    try:
        train = json.loads(path.read_text()).get("train", {})
    except (OSError, ValueError):
        return ""
    fitted = {m: float(train[f"sigma_h/{m}"]) for m in methods if f"sigma_h/{m}" in train}
    if not fitted:
        return ""
    what = ", ".join(f"{m} {s:.2f} m" for m, s in fitted.items())
    return (f": its NLL-calibrated sigma_h ({what}) alone is that wide. From sigma "
            f"{SIGMA_ALL_FAILURES:.2f} x the failure threshold on, a Gaussian gives every "
            "pixel p(failure) > 0.5: the samples' own spread is too small beside the errors, "
            "so the NLL fit widens sigma_h for all")


#: where a part records the tables it found degenerate (table stem -> reasons)
DEGENERATE_FILE = "degenerate.json"


def failure_table_reasons(failure_rate: float, perception_epe_px: float | None,
                          min_failure_rate: float, max_failure_rate: float,
                          max_epe_px: float) -> list[str]:
    """Why a failure-prediction table would measure nothing (empty: it is meaningful)."""
    reasons = []
    if failure_rate < min_failure_rate:
        reasons.append(f"the perception function fails on only {100 * failure_rate:.2f}% of "
                       f"the evaluated pixels (< {100 * min_failure_rate:g}%): there is "
                       "almost nothing to predict")
    if failure_rate > max_failure_rate:
        reasons.append(f"the perception function fails on {100 * failure_rate:.1f}% of the "
                       f"evaluated pixels (> {100 * max_failure_rate:g}%): predicting "
                       "failure everywhere scores well")
    if perception_epe_px is not None and perception_epe_px > max_epe_px:
        reasons.append(f"the perception function's end-point error is "
                       f"{perception_epe_px:.2f} px (> {max_epe_px:g} px): it does not "
                       "work, so its failures have no structure to learn")
    return reasons


def record_degenerate(results_dir: Path, stem: str, reasons: list[str]) -> None:
    """Add (or clear, with no reasons) ``stem``'s entry in ``degenerate.json``."""
    import json

    path = results_dir / DEGENERATE_FILE
    data = json.loads(path.read_text()) if path.is_file() else {}
    if reasons:
        data[stem] = reasons
    else:
        data.pop(stem, None)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    tmp.replace(path)


def recorded_degenerate(results_dir: Path) -> dict[str, list[str]]:
    import json

    path = results_dir / DEGENERATE_FILE
    return json.loads(path.read_text()) if path.is_file() else {}
