"""IVOA's conformal prediction sets over the patch classes (TP / TN / FP / FN).

Class-conditional (Mondrian) sets: each class has its own calibration quantile, so the
true class is in the set at the stated rate for *every* class, not just on average over
the frequent TN patches (evaluation/conformal.py ``class_sets``, with crepes). The
calibration patches come from sessions held out of every fit. The guarantee treats
patches as exchangeable; patches of one frame share its light and weather, so read the
coverage as approximate, and per class."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ipr_exp.evaluation.conformal import class_sets

#: ivoa_conformal_sets.csv's columns, in order
COLUMNS = ["split", "level", "class", "support", "coverage", "mean_set_size",
           "singleton_share", "empty_share", "most_confused_with", "confused_share",
           "calibration_patches"]


def set_rows(split: str, cal_probs: np.ndarray, cal_y: np.ndarray, probs: np.ndarray,
             y: np.ndarray, levels: Sequence[float], classes: Sequence[str]) -> list[dict]:
    """Per level and true class: how often the set holds the class, how large the sets
    are, and which other class most often shares them (what the sizes say: a class whose
    sets are large is one the classifier cannot tell from that other class); and an
    ``all`` row (marginal)."""
    rows = []
    k = len(classes)
    for level in levels:
        sets = class_sets(cal_probs, cal_y, probs, float(level)).astype(bool)
        size = sets.sum(1)
        for c in [*range(k), None]:
            m = np.ones(len(y), bool) if c is None else y == c
            if not m.any():
                continue
            hit = sets[np.flatnonzero(m), y[m]]
            others = sets[m].sum(0).astype(float)
            if c is not None:
                others[c] = -1
            share = others / m.sum()
            j = int(np.argmax(share))
            rows.append({
                "split": split, "level": float(level),
                "class": "all" if c is None else classes[c], "support": int(m.sum()),
                "coverage": float(hit.mean()), "mean_set_size": float(size[m].mean()),
                "singleton_share": float((size[m] == 1).mean()),
                "empty_share": float((size[m] == 0).mean()),
                "most_confused_with": "" if c is None else classes[j],
                "confused_share": np.nan if c is None else float(share[j]),
                "calibration_patches": int(len(cal_y))})
    return rows
