"""How predictable the IVOA labels are from where they occur: a ceiling for any classifier.

A failure caused by something in view (a reflection, SGBM's blind band) stays at roughly the
same image position from one frame to the next; one caused by sensor noise does not. Two
measures per class, over consecutive labelled frames of each session:

- ``persistence``: P(the patch at the same grid cell has the class in the next frame | it has
  it now);
- ``cell_oracle_f1``: the F1 of the best rule "predict the class in the cells where its
  per-cell rate on this very session is >= t" (t on a grid). It is fitted on the data it
  scores, so it is optimistic; a classifier far below it misses position cues, one near it
  has found what position can tell.
"""

from __future__ import annotations

import numpy as np

from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP

THRESHOLDS = tuple(np.round(np.arange(0.05, 1.0, 0.05), 2).tolist())


def _f1(truth: np.ndarray, pred: np.ndarray) -> float:
    tp = float((truth & pred).sum())
    denom = float(truth.sum() + pred.sum())
    return 2 * tp / denom if denom else 0.0


def persistence_rows(sessions: list[np.ndarray], split: str) -> list[dict[str, object]]:
    """One row per failure class; ``sessions`` are (frames, patches) label arrays."""
    rows = []
    for c in (FP, FN):
        now = nxt = 0
        truth_all: list[np.ndarray] = []
        pred_all: dict[float, list[np.ndarray]] = {t: [] for t in THRESHOLDS}
        total = count = 0
        for lab in sessions:
            is_c = lab == c
            known = lab >= 0
            now += int(is_c[:-1].sum())
            nxt += int((is_c[:-1] & is_c[1:]).sum())
            rate = is_c.sum(0) / np.maximum(known.sum(0), 1)
            truth_all.append(is_c[known])
            for t in THRESHOLDS:
                pred_all[t].append(np.broadcast_to(rate >= t, lab.shape)[known])
            total += int(known.sum())
            count += int(is_c.sum())
        truth = np.concatenate(truth_all) if truth_all else np.zeros(0, bool)
        best = max((_f1(truth, np.concatenate(pred_all[t])) for t in THRESHOLDS), default=0.0)
        rows.append({"split": split, "class": CLASSES[c], "patches": count,
                     "share": count / total if total else float("nan"),
                     "persistence": nxt / now if now else float("nan"),
                     "cell_oracle_f1": best})
    return rows


__all__ = ["persistence_rows"]
