"""Conformal bounds on synthetic errors with a known answer (evaluation/conformal.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ipr_exp.evaluation.conformal import (
    FrameScores,
    RiskControlQuantile,
    aci_bound,
    adaptive_conformal,
    class_sets,
    split_conformal,
    tag_coverage,
)
from ipr_exp.evaluation.conformal_study import (
    CONSTANT_ROW,
    ConformalStudy,
    Row,
    informative_verdicts,
)

PIXELS = 500


def _frames(rng: np.random.Generator, n: int, scale: float = 1.0
            ) -> tuple[list[FrameScores], list[np.ndarray]]:
    """Frames whose pixels share a frame-wide error scale (correlated within a frame), with
    a per-pixel sigma that explains the rest: exchangeable across frames."""
    frames, sigmas = [], []
    for _ in range(n):
        sigma = np.exp(rng.normal(0.0, 0.5, PIXELS))
        err = scale * rng.normal(0.0, 1.0, PIXELS) * sigma * np.exp(0.3 * rng.normal())
        frames.append(FrameScores.of(err, sigma, np.zeros(PIXELS), np.ones(PIXELS, bool)))
        sigmas.append(sigma)
    return frames, sigmas


@pytest.mark.parametrize("level", [0.8, 0.9, 0.95])
def test_exchangeable_frames_get_the_level_within_sampling_error(level: float) -> None:
    rng = np.random.default_rng(0)
    n_cal, n_test, repeats = 40, 40, 60
    got = []
    for _ in range(repeats):
        cal, _ = _frames(rng, n_cal)
        test, sig = _frames(rng, n_test)
        got.append(split_conformal(test, sig, RiskControlQuantile(cal), 1 - level).coverage)
    mean = float(np.mean(got))
    se = float(np.std(got)) / np.sqrt(repeats)
    # risk control: expected coverage >= level, and not more than ~1/(n+1) above it
    assert mean >= level - 3 * se, (mean, se)
    assert mean <= level + 1.0 / (n_cal + 1) + 3 * se, (mean, se)


def test_one_pixel_frames_give_the_classic_split_conformal_quantile() -> None:
    scores = np.arange(1.0, 20.0)  # 19 calibration points
    q = RiskControlQuantile([FrameScores(np.array([s])) for s in scores])
    for alpha in (0.1, 0.2, 0.5):
        k = int(np.ceil((len(scores) + 1) * (1 - alpha)))  # the k-th smallest score
        assert q.q(alpha) == scores[k - 1], alpha
    assert q.q(0.04) == float("inf")  # (n + 1) alpha < 1: no finite interval
    assert q.min_frames(0.05) == 19 and q.min_frames(0.1) == 9
    assert q.q(1.0) == 0.0


def test_the_quantile_falls_as_the_level_falls_and_empty_frames_are_skipped() -> None:
    rng = np.random.default_rng(1)
    cal, _ = _frames(rng, 30)
    q = RiskControlQuantile([*cal, FrameScores(np.zeros(0))])
    assert q.n == 30
    qs = [q.q(a) for a in (0.05, 0.1, 0.2, 0.4)]
    assert all(a > b for a, b in zip(qs, qs[1:], strict=False)), qs
    with pytest.raises(ValueError, match="no frame"):
        RiskControlQuantile([FrameScores(np.zeros(0))])


def test_a_shift_breaks_split_conformal_and_aci_recovers_it() -> None:
    rng = np.random.default_rng(2)
    cal, _ = _frames(rng, 60)
    quantile = RiskControlQuantile(cal)
    shifted, sig = _frames(rng, 600, scale=2.0)  # errors twice what calibration saw
    alpha, gamma = 0.1, 0.05
    split = split_conformal(shifted, sig, quantile, alpha)
    aci, levels = adaptive_conformal(shifted, sig, quantile, alpha, gamma)
    assert split.coverage < 0.8  # the guarantee is gone
    assert abs(aci.coverage - 0.9) <= 0.01, aci.coverage
    assert abs(aci.coverage - 0.9) <= aci_bound(alpha, gamma, len(shifted))
    assert levels[0] == alpha and levels[-50:].mean() < alpha  # it widened the intervals
    assert aci.width_m > split.width_m
    # exchangeable frames: ACI stays near the level too
    same, sig2 = _frames(rng, 600)
    assert abs(adaptive_conformal(same, sig2, quantile, alpha, gamma)[0].coverage
               - 0.9) <= 0.015


def test_tag_coverage_counts_each_tags_pixels() -> None:
    frames = [FrameScores(np.array([0.5, 2.0, 0.5, 3.0]))]
    tags = [np.array([1, 1, 2, 2])]  # bit 0: a, bit 1: b
    got = tag_coverage(frames, tags, [1.0], ["a", "b"], min_pixels=2)
    assert got == {"a": 0.5, "b": 0.5}
    assert tag_coverage(frames, tags, [2.5], ["a", "b"], min_pixels=2) == {"a": 1.0, "b": 0.5}
    assert tag_coverage(frames, tags, [1.0], ["a", "b"], min_pixels=3) == {}


def test_class_sets_cover_every_class_at_the_level() -> None:
    """A rare class that marginal sets would often drop keeps its coverage: the sets are
    class-conditional."""
    rng = np.random.default_rng(3)

    def draw(n: int) -> tuple[np.ndarray, np.ndarray]:
        y = rng.choice(4, size=n, p=[0.7, 0.2, 0.07, 0.03])
        logits = rng.normal(0, 1, (n, 4))
        logits[np.arange(n), y] += 1.0
        p = np.exp(logits)
        return p / p.sum(1, keepdims=True), y

    cal_p, cal_y = draw(8000)
    test_p, test_y = draw(8000)
    sets = class_sets(cal_p, cal_y, test_p, confidence=0.9)
    assert sets.shape == (8000, 4)
    for c in range(4):
        cov = sets[test_y == c, c].mean()
        assert 0.86 <= cov <= 0.95, (c, cov)
    # a class no calibration sample has is in every set (nothing can exclude it)
    sets = class_sets(cal_p[cal_y != 3], cal_y[cal_y != 3], test_p, confidence=0.9)
    assert sets[:, 3].all()


def test_the_study_calibrates_each_row_and_scores_the_splits() -> None:
    rng = np.random.default_rng(4)
    n, h, w = 30, 8, 10
    truth = rng.uniform(2, 18, (n, h, w))
    sigma = np.exp(rng.normal(0, 0.5, (n, h, w)))
    estimate = truth + sigma * rng.normal(0, 1, (n, h, w))
    rows = [Row("good", estimate, sigma), Row(CONSTANT_ROW, estimate, np.ones_like(sigma))]
    study = ConformalStudy([0.8, 0.9], aci_gamma=0.05, min_tag_pixels=10,
                           in_range=lambda g, e: np.isfinite(g) & (g <= 20))
    study.calibrate(rows, truth)
    truth2 = rng.uniform(2, 18, (n, h, w))
    sigma2 = np.exp(rng.normal(0, 0.5, (n, h, w)))
    est2 = truth2 + sigma2 * rng.normal(0, 1, (n, h, w))
    tags = np.ones((n, h, w), np.uint16)
    table, series = study.score("ID", [Row("good", est2, sigma2),
                                       Row(CONSTANT_ROW, est2, np.ones_like(sigma2)),
                                       Row("uncalibrated", est2, sigma2)],
                                truth2, tags, ["night"], adaptive=True)
    df = pd.DataFrame(table)
    assert set(df["method"]) == {"good", CONSTANT_ROW}  # no quantile: no row
    assert len(df) == 2 * 2 * 2 and set(df["procedure"]) == {"split", "ACI"}
    good = df[(df["method"] == "good") & (df["procedure"] == "split")]
    const = df[(df["method"] == CONSTANT_ROW) & (df["procedure"] == "split")]
    # sigma that explains the error: narrower than the same width everywhere
    assert (good["width_m"].to_numpy() < const["width_m"].to_numpy()).all()
    assert (df["worst_tag"] == "night").all() and (df["calibration_frames"] == n).all()
    assert ("good", "ACI", 0.9) in series and len(series[("good", "ACI", 0.9)]) == n
    lines = informative_verdicts(df, 0.9, tolerance=0.05)
    assert len(lines) == 1 and "Informative" in lines[0] and "good" in lines[0]


def test_widths_are_compared_at_matched_coverage() -> None:
    from ipr_exp.evaluation.conformal_study import width_at_coverage

    rows = pd.DataFrame({"coverage": [0.8, 0.95, 0.9], "width_m": [1.0, 4.0, 2.0]})
    assert width_at_coverage(rows, 0.9) == pytest.approx(2.0)
    assert width_at_coverage(rows, 0.85) == pytest.approx(np.sqrt(2.0))  # log-linear
    assert np.isnan(width_at_coverage(rows, 0.97))  # beyond what was measured
    rows.loc[1, "width_m"] = np.inf  # an infinite level is left out
    assert np.isnan(width_at_coverage(rows, 0.93))
