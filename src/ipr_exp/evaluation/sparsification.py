"""Ranking quality of a predicted uncertainty: sparsification curves, AUSE, AURG, AUROC.

The stereo-confidence literature's measures (Ilg et al., ECCV 2018; Poggi et al., CVPR
2020), complementing the paper's thresholded precision / recall: sort the pixels by
predicted sigma, remove the most uncertain fraction f, and take the mean absolute depth
error of the rest. The oracle removes pixels by their true error instead; *AUSE* is the
area between the two curves (0: the uncertainty orders pixels exactly as their errors),
*AURG* the area between the flat curve of a random removal (the overall mean error) and
the method's curve (> 0: better than random). Areas are in metres, over f in [0, 1),
unnormalised. AUROC scores p(failure) as a ranking of the failure pixels
(scikit-learn).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.metrics import roc_auc_score

#: removed fractions f = 0, 0.01, ..., 0.99
FRACTIONS = np.arange(100) / 100.0


@dataclass
class Sparsification:
    """Mean |error| of the kept pixels after removing each fraction (method, oracle)."""

    fractions: np.ndarray
    method: np.ndarray
    oracle: np.ndarray

    @property
    def ause(self) -> float:
        return float(np.mean(self.method - self.oracle))

    @property
    def aurg(self) -> float:
        return float(np.mean(self.method[0] - self.method))


def _kept_means(abs_err_sorted: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Mean of the first ceil((1 - f) N) values (the most certain kept) for each f."""
    n = abs_err_sorted.size
    csum = np.concatenate([[0.0], np.cumsum(abs_err_sorted, dtype=np.float64)])
    keep = np.maximum(1, np.ceil((1.0 - fractions) * n - 1e-9).astype(np.int64))
    return csum[keep] / keep


def sparsification(errors: np.ndarray, sigma: np.ndarray,
                   fractions: np.ndarray = FRACTIONS) -> Sparsification:
    """Curves for per-pixel ``errors`` (signed or absolute) and predicted ``sigma``.

    Ties in sigma keep the pixels' order (a stable sort), so a constant sigma behaves like
    an arbitrary fixed removal order, not like the oracle.
    """
    e = np.abs(np.asarray(errors, dtype=np.float64)).ravel()
    s = np.broadcast_to(np.asarray(sigma, dtype=np.float64), np.shape(errors)).ravel()
    if e.size == 0:
        raise ValueError("sparsification: no pixels")
    if not (np.isfinite(e).all() and np.isfinite(s).all()):
        raise ValueError("sparsification: errors and sigma must be finite (mask first)")
    by_sigma = e[np.argsort(s, kind="stable")]
    oracle = np.sort(e)
    return Sparsification(np.asarray(fractions, float), _kept_means(by_sigma, fractions),
                          _kept_means(oracle, fractions))


def failure_auroc(errors: np.ndarray, p_failure: np.ndarray, threshold_m: float) -> float:
    """AUROC of p(failure) against |error| > threshold; NaN when one class is absent."""
    truth = np.abs(np.asarray(errors)).ravel() > threshold_m
    p = np.broadcast_to(np.asarray(p_failure, dtype=np.float64), np.shape(errors)).ravel()
    if truth.all() or not truth.any():
        return float("nan")
    return float(roc_auc_score(truth, p))


