"""Ranking scores, the labelled-patch NLL and the obstacle errors, on hand-built cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ipr_exp.evaluation.ivoa_metrics import label_tolerance, patch_nll, ranking_scores
from ipr_exp.evaluation.obstacle_errors import (
    OperatingPoint,
    choose_operating_point,
    count_errors,
    per_100m,
)
from ipr_exp.introspection.patch_classifier import PatchClassifier
from ipr_exp.labelers.cross_sensor import FN, FP, TN, TP


def _probs(rows: list[list[float]]) -> np.ndarray:
    return np.asarray(rows, dtype=np.float64)


def test_ranking_scores_one_vs_rest() -> None:
    y = np.array([FP, FP, TN, TN, FN, TP])
    # p(FP) ranks both FPs on top; p(FN) ranks the FN last of all.
    p = _probs([[0, 0.05, 0.9, 0.05], [0, 0.15, 0.8, 0.05], [0, 0.65, 0.3, 0.05],
                [0, 0.75, 0.2, 0.05], [0.1, 0.8, 0.1, 0.0], [0.5, 0.1, 0.0, 0.4]])
    r = ranking_scores(y, p)
    assert r["FP"]["auroc"] == pytest.approx(1.0) and r["FP"]["ap"] == pytest.approx(1.0)
    assert r["FN"]["auroc"] == pytest.approx(0.0)
    assert r["FN"]["ap"] == pytest.approx(1 / 6)  # the only FN is ranked last of six
    assert math.isnan(ranking_scores(np.array([TN, TN]), p[:2])["FP"]["auroc"])


def _nll(p: np.ndarray, labels: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """patch_nll of the classifier's distribution at the labels' tolerance (0.5 m, 10 %)."""
    alpha = label_tolerance(ref, 0.5, 0.1, 10.0)
    dist = PatchClassifier(alpha_m=0.5, r_max_m=10.0).error_distribution(p, alpha)
    return patch_nll(dist, labels)


def test_nll_uses_the_labels_tolerance() -> None:
    """The issue's case: a TP at 7.3 m seen at 8.0 m (inside max(0.5, 0.73) m), p = 0.97.
    With a fixed 0.5 m bin this scored 6.86; in the label's own band it is likely."""
    p = _probs([[0.97, 0.0, 0.02, 0.01]])
    nll = _nll(p, np.array([TP]), np.array([7.3]))
    assert label_tolerance(np.array([7.3]), 0.5, 0.1, 10.0)[0] == pytest.approx(0.73)
    assert nll[0] == pytest.approx(-math.log(0.97 / (2 * 0.73)))
    assert nll[0] < 1.0


def test_nll_scores_every_labelled_patch_and_reports_infinite() -> None:
    """FP / FN patches seen by one side only are scored in their tail; a piece with no
    probability is infinite (counted, not averaged); unlabelled patches are NaN."""
    p = _probs([[0.1, 0.6, 0.3, 0.0], [0.1, 0.6, 0.3, 0.0], [0.1, 0.6, 0.3, 0.0],
                [0.25, 0.25, 0.25, 0.25]])
    labels = np.array([FP, FN, TN, -1])
    ref = np.array([np.nan, 4.0, np.nan, np.nan])
    nll = _nll(p, labels, ref)
    assert nll[0] == pytest.approx(-math.log(0.3 / (10.0 - 0.5)))
    assert np.isinf(nll[1])
    assert nll[2] == pytest.approx(-math.log(0.7 / 1.0))
    assert np.isnan(nll[3])


def _obstacle_case() -> tuple[np.ndarray, ...]:
    """patch: 0 FP ghost (SGBM obstacle, nothing there), 1 TP, 2 FN missed (SGBM sees
    nothing), 3 TN, 4 FN too far (SGBM sees it farther), 5 TN; with class probabilities."""
    labels = np.array([FP, TP, FN, TN, FN, TN])
    pred = np.array([True, True, False, False, True, False])
    ref = np.array([False, True, True, False, True, False])
    p = _probs([[0, 0, 0.9, 0.1], [0.9, 0, 0.1, 0], [0, 0.2, 0, 0.8], [0, 0.9, 0, 0.1],
                [0.5, 0, 0, 0.5], [0, 0.3, 0, 0.7]])
    return labels, pred, ref, p


def test_obstacle_errors_before_and_after_introspection() -> None:
    labels, pred, ref, p = _obstacle_case()
    raw = count_errors(labels, pred, ref)
    assert (raw["false_obstacles"], raw["missed_obstacles"]) == (1, 2)
    after = count_errors(labels, pred, ref, p, OperatingPoint(drop_fp_at=0.5, flag_fn_at=0.5))
    # ghost dropped; FN 2 flagged (fixed); TN 5 flagged (a new false obstacle); the
    # too-far FN stays missed.
    assert (after["false_obstacles"], after["missed_obstacles"]) == (1, 1)
    # Dropping everything SGBM sees turns its true obstacle into a miss.
    drop_all = count_errors(labels, pred, ref, p, OperatingPoint(drop_fp_at=0.0))
    assert (drop_all["false_obstacles"], drop_all["missed_obstacles"]) == (0, 3)
    never = count_errors(labels, pred, ref, p, OperatingPoint())
    assert never == raw


def test_operating_point_minimises_errors_on_the_given_patches() -> None:
    labels, pred, ref, p = _obstacle_case()
    op = choose_operating_point(labels, pred, ref, p)
    assert 0.1 < op.drop_fp_at <= 0.9  # drops the ghost, keeps the true obstacle
    assert 0.7 < op.flag_fn_at <= 0.8  # flags FN 2 (0.8) but not TN 5 (0.7)
    e = count_errors(labels, pred, ref, p, op)
    assert (e["false_obstacles"], e["missed_obstacles"]) == (0, 1)  # the too-far FN stays
    assert per_100m(3, 150.0) == pytest.approx(2.0)
    assert math.isnan(per_100m(3, 0.0))


def test_nll_mean_takes_every_patch_under_the_density_floor() -> None:
    """Issue 30, item 5: an infinite NLL is floored, not left out of the mean."""
    from ipr_exp.evaluation.ivoa_metrics import (
        DENSITY_FLOOR,
        classification_rows,
        floored_mean_nll,
    )

    cap = -math.log(DENSITY_FLOOR)
    assert floored_mean_nll(np.array([1.0, np.inf, np.nan])) == pytest.approx((1 + cap) / 2)
    assert math.isnan(floored_mean_nll(np.array([np.nan])))
    y = np.array([TP, TP, FN, FN])
    nll = np.array([0.5, 1.5, np.inf, 2.0])
    rows = classification_rows(y, np.eye(4)[y], "ID", "ground_truth", nll, np.isinf(nll))
    by = {r["class"]: r for r in rows}
    assert by["TP"]["nll"] == pytest.approx(1.0) and by["TP"]["nll_infinite"] == 0
    assert by["FN"]["nll"] == pytest.approx((cap + 2.0) / 2)
    assert by["FN"]["nll_infinite_share"] == pytest.approx(0.5)
    assert by["macro avg"]["nll"] == pytest.approx((0.5 + 1.5 + cap + 2.0) / 4)
    assert by["macro avg"]["nll_infinite"] == 1


def test_operating_point_prices_a_missed_obstacle_above_a_false_one() -> None:
    """Issue 30, item 5: flagging the one missed obstacle (p(FN) 0.4) also flags two free
    patches (p(FN) 0.5); dropping the ghost (p(FP) 0.6) also drops a real obstacle (0.7).
    At equal prices neither pays; at 5 false per missed one the flag pays and the drop
    never does."""
    labels = np.array([FN, TN, TN, FP, TP])
    pred = np.array([False, False, False, True, True])
    ref = np.array([True, False, False, False, True])
    p = _probs([[0, 0.6, 0, 0.4], [0, 0.5, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.6, 0.4],
                [0.3, 0, 0.7, 0]])
    even = choose_operating_point(labels, pred, ref, p)
    assert (even.drop_fp_at, even.flag_fn_at, even.missed_cost) == (1.01, 1.01, 1.0)
    priced = choose_operating_point(labels, pred, ref, p, missed_cost=5.0)
    assert priced.drop_fp_at == 1.01 and 0.35 < priced.flag_fn_at <= 0.4
    assert priced.missed_cost == 5.0
    e = count_errors(labels, pred, ref, p, priced)
    assert (e["false_obstacles"], e["missed_obstacles"]) == (3, 0)
    with pytest.raises(ValueError, match="missed_cost"):
        choose_operating_point(labels, pred, ref, p, missed_cost=0.5)


def test_label_persistence_tells_fixed_causes_from_noise() -> None:
    from ipr_exp.evaluation.label_persistence import persistence_rows

    fixed = np.full((20, 10), TN)
    fixed[:, 3] = FN  # the same cell every frame (a blind band)
    rng = np.random.default_rng(0)
    noisy = np.where(rng.random((20, 10)) < 0.1, FP, TN)  # a ghost anywhere, any frame
    noisy[0, 0] = -1  # unlabelled patches are skipped
    rows = {r["class"]: r for r in persistence_rows([fixed, noisy], "ID")}
    assert rows["FN"]["persistence"] == pytest.approx(1.0)
    assert rows["FN"]["cell_oracle_f1"] == pytest.approx(1.0)
    assert rows["FP"]["persistence"] < 0.3
    assert rows["FP"]["cell_oracle_f1"] < 0.5
    assert rows["FN"]["patches"] == 20 and rows["FP"]["share"] == pytest.approx(
        (noisy == FP).sum() / 399)


def test_label_noise_counts_only_patches_both_references_label() -> None:
    from ipr_exp.evaluation.label_noise import LabelAgreement, pooled_noise_rate

    acc = LabelAgreement()
    assert np.isnan(acc.noise_rate)
    acc.add(np.array([TP, TN, FP, -1, FN]), np.array([TP, FP, FP, TN, -1]))
    assert (acc.agree, acc.total) == (2, 3) and acc.noise_rate == pytest.approx(1 / 3)
    assert pooled_noise_rate([(3, 1 / 3), (1, 0.0), (0, float("nan"))]) == pytest.approx(0.25)
    assert np.isnan(pooled_noise_rate([(0, float("nan"))]))


def test_split_label_stats_count_classes_noise_and_the_depth_error() -> None:
    from ipr_exp.evaluation.label_noise import SplitLabelStats
    from ipr_exp.labelers.cross_sensor import CLASSES

    stats = SplitLabelStats(CLASSES)
    stats.add(np.array([TP, TN, FP, -1, FN]), np.array([[1.0, -3.0], [np.nan, 2.0]]),
              np.array([TP, FP, FP, TN, -1]))
    stats.add(np.array([TN, TN]), np.full((2, 2), np.nan), None)  # no GT, no finite error
    summary = stats.summary()
    assert summary["class_counts"] == {"TP": 1, "TN": 3, "FP": 1, "FN": 1}
    assert summary["compared_patches"] == 3
    assert summary["label_noise_rate"] == pytest.approx(1 / 3)
    metrics = stats.metrics("id_test")
    assert metrics["depth_mae_vs_reference_id_test"] == pytest.approx(2.0)
    assert metrics["labels_id_test_TN"] == 3.0
    assert np.isnan(SplitLabelStats(CLASSES).metrics("x")["depth_mae_vs_reference_x"])


def test_obstacle_rows_and_headline_metrics_of_one_split() -> None:
    from ipr_exp.evaluation.ivoa_metrics import classification_rows, headline_metrics
    from ipr_exp.evaluation.obstacle_errors import driven_m, error_rows

    poses = np.repeat(np.eye(4)[None], 4, axis=0)
    poses[:, 0, 3] = [0.0, 3.0, 3.0, 7.0]
    assert driven_m(poses, np.array([0, 1, 3])) == pytest.approx(7.0)
    assert np.isnan(driven_m(None, np.array([0, 1])))
    y = np.array([TP, TN, FP, FN])
    probs = np.eye(4)[[TP, TN, FP, TN]]
    pred_obs, ref_obs = np.array([1, 0, 1, 0], bool), np.array([1, 0, 0, 1], bool)
    raw, after = error_rows("ID", "ground_truth", y, pred_obs, ref_obs, probs,
                            OperatingPoint(drop_fp_at=0.5), 50.0)
    assert (raw["method"], after["method"]) == ("SGBM", "SGBM + introspection")
    assert (raw["false_obstacles"], raw["missed_obstacles"]) == (1, 1)
    assert (after["false_obstacles"], after["missed_obstacles"]) == (0, 1)
    assert raw["errors_per_100m"] == pytest.approx(4.0) and np.isnan(raw["drop_fp_at"])
    rows = classification_rows(y, probs, "ID", "ground_truth", np.zeros(4), np.zeros(4, bool))
    assert [r["class"] for r in rows] == ["TP", "TN", "FP", "FN", "macro avg"]
    # the decision rule's classes, when given, are what precision / recall / F1 score
    ruled = classification_rows(y, probs, "ID", "ground_truth", y_pred=y)
    assert ruled[3]["f1"] == 1.0 and ruled[-1]["f1"] == 1.0
    assert ruled[3]["auroc"] == rows[3]["auroc"]
    m = headline_metrics("id", rows, [raw, after])
    assert m["ivoa_id_FP_f1"] == 1.0 and m["ivoa_id_FN_f1"] == 0.0
    assert m["ivoa_id_errors_per_100m_introspection"] == pytest.approx(2.0)


def test_blind_band_share_of_each_patch() -> None:
    from ipr_exp.evaluation.error_sources import blind_band_frac, tag_fractions
    from ipr_exp.perception.obstacles import PatchGrid

    grid = PatchGrid(32, 8, 8, 8)  # four patches side by side
    assert blind_band_frac(grid, 12).tolist() == [1.0, 0.5, 0.0, 0.0]
    tags = np.zeros((8, 32), np.uint16)
    tags[:, :4] = 1 << 1
    frac = tag_fractions(tags, grid, [0, 1])
    assert frac.shape == (4, 2) and frac[:, 0].sum() == 0 and frac[0, 1] == 0.5
    assert tag_fractions(None, grid, [0, 1]).shape == (4, 2)
