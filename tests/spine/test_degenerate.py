"""REPORT.md says which tables measure nothing: hand-made tables, known verdicts."""

from __future__ import annotations

import pandas as pd

from ipr_exp.report.degenerate import degenerate_notes


def _write(d, stem, rows):
    pd.DataFrame(rows).to_csv(d / f"{stem}.csv", index=False)


def test_degenerate_tables_are_named_and_healthy_ones_are_not(tmp_path):
    _write(tmp_path, "failure_prediction_id", [
        {"method": "IPr", "f1": 0.5, "failure_rate": 0.999, "predicted_failure_rate": 1.0},
        {"method": "Ensemble", "f1": 0.5, "failure_rate": 0.999,
         "predicted_failure_rate": 0.7}])
    _write(tmp_path, "failure_prediction_ood", [
        {"method": "IPr", "f1": 0.6, "failure_rate": 0.08, "predicted_failure_rate": 0.1}])
    _write(tmp_path, "slam_aggregate", [
        {"method": "ORB-SLAM", "dataset": "easy", "trans_err_pct": 2.0, "failures": 1},
        {"method": "IV-SLAM", "dataset": "easy", "trans_err_pct": 2.0, "failures": 1},
        {"method": "ORB-SLAM", "dataset": "hard", "trans_err_pct": 9.0, "failures": 3},
        {"method": "IV-SLAM", "dataset": "hard", "trans_err_pct": 6.0, "failures": 2}])
    _write(tmp_path, "ivoa_classification", [
        {"split": "ID", "reference": "ground_truth", "class": "FP", "f1": 0.6},
        {"split": "ID", "reference": "ground_truth", "class": "FN", "f1": 0.02}])
    _write(tmp_path, "hard_case_effects", [
        {"tag": "untagged_textured", "perception": "SGBM", "split": "id", "metric": "bad_2",
         "error_in_tag": 0.03},
        {"tag": "untagged_textured", "perception": "Net", "split": "id", "metric": "bad_2",
         "error_in_tag": 0.8}])
    text = "\n".join(degenerate_notes(tmp_path))
    assert "`failure_prediction_id` is degenerate" in text
    assert "failure_prediction_ood` is degenerate" not in text
    assert "IPr predict(s) one constant class" in text
    assert "(easy): IV-SLAM equals ORB-SLAM" in text and "(hard)" not in text
    assert "class FN F1 0.02" in text and "class FP" not in text
    assert "Net has bad-2 0.80" in text and "SGBM" not in text


def test_no_tables_no_notes(tmp_path):
    assert degenerate_notes(tmp_path) == []


def test_a_calibrated_baseline_flagged_constant_names_its_sigma_h(tmp_path):
    """MC-Dropout at profile=default: sigma_h 1.69 m, every pixel p(failure) > 0.5."""
    import json

    _write(tmp_path, "failure_prediction_id", [
        {"method": "IPr", "failure_rate": 0.26, "predicted_failure_rate": 0.33},
        {"method": "MCDropout", "failure_rate": 0.26, "predicted_failure_rate": 1.0}])
    (tmp_path / "stereo_uncertainty_metrics.json").write_text(json.dumps(
        {"train": {"sigma_h/MCDropout": 1.6912, "sigma_h/Ensemble": 0.78}}))
    (note,) = degenerate_notes(tmp_path)
    assert "MCDropout predict(s) one constant class" in note
    assert "sigma_h (MCDropout 1.69 m)" in note and "Ensemble" not in note
    assert "1.48 x the failure threshold" in note


def test_a_baseline_that_predicts_no_failure_is_not_called_too_wide(tmp_path):
    import json

    _write(tmp_path, "failure_prediction_id", [
        {"method": "MCDropout", "failure_rate": 0.26, "predicted_failure_rate": 0.0}])
    (tmp_path / "stereo_uncertainty_metrics.json").write_text(json.dumps(
        {"train": {"sigma_h/MCDropout": 0.01}}))
    (note,) = degenerate_notes(tmp_path)
    assert "MCDropout predict(s) one constant class" in note and "sigma_h" not in note
