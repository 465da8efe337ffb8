"""Hand-built cases with known answers: sparsification / AUSE / AURG, AUROC, the
perception-accuracy table, and the degenerate-table guard as REPORT.md shows it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.evaluation.sparsification import failure_auroc, sparsification
from ipr_exp.experiments.stereo_uncertainty import guard_degenerate
from ipr_exp.pipeline import StageContext
from ipr_exp.report.degenerate import failure_table_reasons
from ipr_exp.stages.report import build_report

QUARTERS = np.array([0.0, 0.25, 0.5, 0.75])


def test_sparsification_of_a_perfect_and_a_reversed_ranking() -> None:
    err = np.array([1.0, 2.0, 3.0, 4.0])
    perfect = sparsification(err, err, QUARTERS)
    np.testing.assert_allclose(perfect.oracle, [2.5, 2.0, 1.5, 1.0])
    np.testing.assert_allclose(perfect.method, perfect.oracle)
    assert perfect.ause == 0.0 and perfect.aurg == pytest.approx(0.75)
    # most certain = largest error: removing "uncertain" pixels keeps the worst ones
    reversed_ = sparsification(err, -err, QUARTERS)
    np.testing.assert_allclose(reversed_.method, [2.5, 3.0, 3.5, 4.0])
    assert reversed_.ause == pytest.approx(1.5)
    assert reversed_.aurg == pytest.approx(-0.75)
    # signed errors count by magnitude; a constant sigma is no better than random order
    flat = sparsification(-err[[3, 0, 2, 1]], np.ones(4), QUARTERS)
    assert flat.ause > 0 and flat.method[0] == pytest.approx(2.5)


def test_sparsification_refuses_unmasked_values() -> None:
    with pytest.raises(ValueError, match="finite"):
        sparsification(np.array([1.0, np.nan]), np.ones(2))
    with pytest.raises(ValueError, match="no pixels"):
        sparsification(np.array([]), np.array([]))


def test_auroc_of_p_failure() -> None:
    err = np.array([0.1, 0.5, 2.0, 3.0])
    assert failure_auroc(err, np.array([0.1, 0.2, 0.8, 0.9]), 1.0) == 1.0
    assert failure_auroc(err, np.array([0.9, 0.8, 0.2, 0.1]), 1.0) == 0.0
    assert np.isnan(failure_auroc(np.array([0.1, 0.2]), np.array([0.3, 0.4]), 1.0))


def test_perception_accuracy_counts_missing_estimates_as_bad() -> None:
    fxb = 10.0
    gt_depth = np.full((2, 4), 5.0)  # disparity 2 px everywhere
    gt_depth[1, 3] = 50.0            # beyond max_depth: not evaluated
    disp = np.array([[2.0, 2.5, 3.5, np.nan],
                     [7.0, 2.0, 2.0, 2.0]])
    acc = AccuracyAccumulator(max_depth_m=20.0, threshold_m=1.0)
    acc.add(disp, gt_depth, fxb)
    row = acc.row("F", "id_test")
    assert row["pixels"] == 7 and row["valid_frac"] == pytest.approx(6 / 7)
    # errors of the 6 estimated pixels: 0, 0.5, 1.5, 5, 0, 0
    assert row["epe"] == pytest.approx(7.0 / 6)
    assert row["bad_1"] == pytest.approx(3 / 7)   # 1.5, 5 and the missing one
    assert row["bad_2"] == pytest.approx(2 / 7)
    assert row["bad_4"] == pytest.approx(2 / 7)
    # depth errors: 0, 1, 2.14, 3.57, 0, 0 -> failures 1 (>1 m is strict) ... plus missing
    assert row["failure_rate"] == pytest.approx(3 / 7)
    with pytest.raises(ValueError, match="ground truth"):
        acc.add(disp[:, :2], gt_depth, fxb)


class _Tracker:
    def __init__(self) -> None:
        self.tags: dict[str, str] = {}

    def set_tag(self, key: str, value: str) -> None:
        self.tags[key] = value


def test_a_degenerate_failure_table_is_said_in_the_log_mlflow_and_above_the_table(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    cfg = OmegaConf.create({"stereo_uncertainty": {
        "degenerate": {"min_failure_rate": 0.01, "max_failure_rate": 0.9,
                       "max_perception_epe_px": 3.0}}})
    tracker = _Tracker()
    ctx = StageContext(cfg, tracker, tmp_path, tmp_path / "work", tmp_path / "data",  # type: ignore[arg-type]
                       part="stereo_uncertainty")
    pd.DataFrame([{"method": "IPr", "precision": 1.0, "recall": 1.0, "f1": 1.0, "nll": 0.1,
                   "failure_rate": 0.999}]).to_csv(tmp_path / "failure_prediction_id.csv",
                                                   index=False)
    with caplog.at_level("WARNING"):
        reasons = guard_degenerate(ctx, "failure_prediction_id", 0.999, 11.0)
    assert len(reasons) == 2 and "predicting failure everywhere" in reasons[0]
    assert "end-point error is 11.00 px" in reasons[1]
    assert "failure_prediction_id is degenerate" in caplog.text
    assert "degenerate.failure_prediction_id" in tracker.tags
    assert "failure_prediction_id" in json.loads((tmp_path / "degenerate.json").read_text())
    report = build_report(tmp_path, "fast")
    above = report.index("**This table is degenerate and measures nothing:**")
    assert above < report.index("Ours (`failure_prediction_id.csv`)")
    assert "Read this first" in report
    # a meaningful table clears the entry
    pd.DataFrame([{"method": "IPr", "precision": 0.7, "recall": 0.7, "f1": 0.7, "nll": 0.1,
                   "failure_rate": 0.2}]).to_csv(tmp_path / "failure_prediction_id.csv",
                                                 index=False)
    assert guard_degenerate(ctx, "failure_prediction_id", 0.2, 0.8) == []
    assert "degenerate" not in build_report(tmp_path, "fast").lower()


def test_degenerate_reasons_follow_the_limits() -> None:
    assert failure_table_reasons(0.2, 0.9, 0.01, 0.9, 3.0) == []
    assert "almost nothing to predict" in failure_table_reasons(0.005, 0.9, 0.01, 0.9, 3.0)[0]
    assert failure_table_reasons(0.2, None, 0.01, 0.9, 3.0) == []
