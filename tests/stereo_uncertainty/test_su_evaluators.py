"""The learned-stereo evaluators the stage drivers feed (issue 28: drivers only load, loop
and write): F's error metrics, per-method means, and the failure study's tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.evaluation.failure_prediction import METRIC_COLUMNS, FailurePrediction
from ipr_exp.evaluation.failure_study import GT_ROW, FailureStudy
from ipr_exp.evaluation.perception_accuracy import f_error_metrics, method_means
from ipr_exp.methods.base import MethodOutput


def test_f_error_metrics_score_in_range_pixels_only() -> None:
    gt = np.array([[[2.0, 5.0, np.nan, 30.0]]])
    f = np.array([[[2.5, 7.0, 1.0, 1.0]]])
    m = f_error_metrics("id_test", f, gt, max_depth_m=20.0, threshold_m=1.0)
    assert m == {"id_test/f_depth_mae_m": pytest.approx(1.25),
                 "id_test/f_failure_rate": pytest.approx(0.5), "id_test/frames": 1.0}


def test_method_means_name_the_first_method_plainly() -> None:
    df = pd.DataFrame({"method": ["net", "net", "SGBM"], "split": "id", "sequence": "s",
                       "frame": [0, 1, 0], "epe": [1.0, 3.0, 5.0], "bad_2": [0.1, np.nan, 0.2]})
    assert method_means(df, "net") == {"stereo_epe": 2.0, "stereo_bad_2": pytest.approx(0.1),
                                       "stereo_SGBM_epe": 5.0,
                                       "stereo_SGBM_bad_2": pytest.approx(0.2)}


def test_failure_study_scores_every_row_and_keeps_the_paper_columns_first() -> None:
    rng = np.random.default_rng(0)
    gt = rng.uniform(2, 10, (3, 6, 8)).astype(np.float32)
    est = gt + rng.normal(0, 1.5, gt.shape).astype(np.float32)
    data = {"left": np.zeros((3, 6, 8, 3), np.uint8), "depth": gt, "f_depth": est,
            "name": np.array(["a/0", "a/1", "a/2"])}
    wide, narrow = Gaussian(np.full(gt.shape, 1.5)), Gaussian(np.full(gt.shape, 0.05))
    study = FailureStudy(FailurePrediction())
    df = study.add_split("ID", data, [MethodOutput("Wide", est, wide),
                                      MethodOutput("Narrow", est, narrow)])
    assert list(df.columns[:len(METRIC_COLUMNS)]) == METRIC_COLUMNS
    assert list(df["method"]) == ["Wide", "Narrow"]
    nll = df.set_index("method")["nll"]
    assert nll["Wide"] < nll["Narrow"]  # the right spread is the better density
    assert study.metrics["ID/Wide/nll"] == nll["Wide"]
    assert list(study.panels[0]["rows"]) == [GT_ROW, "Wide", "Narrow"]
    assert study.f_failure_rate(data) == pytest.approx(float((np.abs(est - gt) > 1.0).mean()))
