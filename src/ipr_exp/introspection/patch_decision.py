"""IVOA's decision rule: which class a patch gets from I_F's calibrated probabilities,
per-class weights chosen for macro F1 on held-out training frames."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP, TP

#: Per-class weights the decision rule may give TP, FP and FN (TN's stays 1): half octaves
#: from 1/4 to 1024, enough to lift a class whose calibrated probability is 1 / 500 of TN's.
CLASS_WEIGHTS = tuple(float(2.0 ** (k / 2)) for k in range(-4, 21))


#: Coordinate-ascent sweeps over TP, FP, FN when choosing the class weights (at most).
WEIGHT_SWEEPS = 4


def macro_f1(labels: np.ndarray, pred: np.ndarray) -> float:
    """scikit-learn's macro F1 over the four classes (a class never true nor predicted
    scores 0, so it shifts every rule alike)."""
    from sklearn.metrics import f1_score

    return float(f1_score(labels, pred, labels=list(range(len(CLASSES))), average="macro",
                          zero_division=0))


def weighted_argmax(probs: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """The decision rule: the class maximising ``weights[c] * probs[:, c]`` (plain argmax
    for weights None or all 1)."""
    p = np.asarray(probs, np.float64)
    if weights is not None:
        p = p * np.asarray(weights, np.float64)[None, :]
    return p.argmax(axis=1)


def choose_class_weights(probs: np.ndarray, labels: np.ndarray,
                         grid: Sequence[float] = CLASS_WEIGHTS,
                         sweeps: int = WEIGHT_SWEEPS) -> np.ndarray:
    """Per-class weights of :func:`weighted_argmax` that maximise macro F1 on ``labels``.

    TN's weight is fixed to 1; TP, FP and FN are searched on ``grid`` one at a time
    (coordinate ascent, at most ``sweeps`` sweeps). A weight moves only for a strictly
    higher macro F1, and the grid is tried nearest 1 first, so ties keep the mildest
    weight: the search is deterministic. A class absent from ``labels`` keeps weight 1
    (nothing to score it on).
    """
    labels = np.asarray(labels, np.int64)
    probs = np.asarray(probs, np.float64)
    w = np.ones(len(CLASSES))
    if not len(labels):
        return w
    present = set(np.unique(labels).tolist())
    free = [c for c in (TP, FP, FN) if c in present]
    order = sorted((float(v) for v in grid), key=lambda v: (abs(np.log(v)), v))
    best = macro_f1(labels, weighted_argmax(probs, w))
    for _ in range(int(sweeps)):
        moved = False
        for c in free:
            for v in order:
                if v == w[c]:
                    continue
                trial = w.copy()
                trial[c] = v
                score = macro_f1(labels, weighted_argmax(probs, trial))
                if score > best + 1e-12:
                    best, w, moved = score, trial, True
        if not moved:
            break
    return w
