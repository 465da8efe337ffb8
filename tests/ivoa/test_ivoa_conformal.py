"""IVOA's conformal class sets: what the rows say on a case with a known answer."""

from __future__ import annotations

import numpy as np

from ipr_exp.evaluation.ivoa_conformal import set_rows

CLASSES = ["TP", "TN", "FP", "FN"]


def test_a_class_the_classifier_confuses_shares_its_sets_with_that_class() -> None:
    """FP and FN get the same probabilities (the classifier cannot tell them apart), TP
    and TN are sure: FP's sets hold FN, TP's are singletons."""
    rng = np.random.default_rng(0)

    def draw(n: int) -> tuple[np.ndarray, np.ndarray]:
        y = rng.integers(0, 4, n)
        p = np.full((n, 4), 0.02)
        p[y == 0, 0] = p[y == 1, 1] = 0.94
        both = np.isin(y, (2, 3))
        p[both, 2] = p[both, 3] = 0.48
        p += rng.uniform(0, 0.01, p.shape)
        return p / p.sum(1, keepdims=True), y

    cal_p, cal_y = draw(4000)
    p, y = draw(4000)
    rows = {r["class"]: r for r in set_rows("ID", cal_p, cal_y, p, y, [0.9], CLASSES)}
    assert set(rows) == {*CLASSES, "all"}
    for c in CLASSES:
        assert 0.85 <= rows[c]["coverage"] <= 0.95, rows[c]
    assert rows["FP"]["most_confused_with"] == "FN" and rows["FP"]["confused_share"] > 0.8
    assert rows["FN"]["most_confused_with"] == "FP"
    assert rows["TP"]["mean_set_size"] < 1.1 and rows["FP"]["mean_set_size"] > 1.6
    assert rows["all"]["support"] == 4000 and rows["all"]["calibration_patches"] == 4000
