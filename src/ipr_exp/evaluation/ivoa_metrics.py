"""How well the depth introspection function ranks and scores the patches it classifies.

Two measures beside the class-wise precision / recall / F1 of ``ivoa_classification.csv``:

- ranking quality per failure class (FP, FN): AUROC and average precision, one-vs-rest on
  the predicted class probability (scikit-learn), which do not depend on the decision rule
  (precision / recall / F1 do);
- the NLL of the piecewise error distribution on every labelled patch, with the bin
  edges at the labels' own tolerance ``max(tolerance_m, tolerance_frac * reference
  distance)``, so the distribution is scored on exactly the event the label records.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ipr_exp.contracts.distributions import Piecewise
from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP, TN, TP, tolerance


def ranking_scores(y_true: np.ndarray, probs: np.ndarray) -> dict[str, dict[str, float]]:
    """AUROC and average precision of ``probs[:, c]`` for each class c, one vs rest.

    NaN where the class is absent or is the only class present (both scores undefined).
    """
    from sklearn.metrics import average_precision_score, roc_auc_score

    y_true = np.asarray(y_true)
    out: dict[str, dict[str, float]] = {}
    for c, name in enumerate(CLASSES):
        pos = y_true == c
        if pos.all() or not pos.any():
            out[name] = {"auroc": float("nan"), "ap": float("nan")}
            continue
        out[name] = {"auroc": float(roc_auc_score(pos, probs[:, c])),
                     "ap": float(average_precision_score(pos, probs[:, c]))}
    return out


def label_tolerance(ref_dist: np.ndarray, tolerance_m: float, tolerance_frac: float,
                    r_max: float) -> np.ndarray:
    """The labeler's TP band half-width per patch, as the central piece's half-width (no
    wider than the tails allow, which only matters past 5 x r_max)."""
    return np.minimum(tolerance(ref_dist, tolerance_m, tolerance_frac), 0.5 * r_max)


def label_errors(labels: np.ndarray, alpha: np.ndarray, r_max: float) -> np.ndarray:
    """A signed error inside the piece of the distribution each label stands for.

    TP and TN sit in the central piece (error 0), FP in the negative tail and FN in the
    positive tail (their midpoints). A patch seen by only one side has no metric error,
    but its label still says which piece the error fell in; that is what is scored.
    """
    labels = np.asarray(labels)
    mid = (np.asarray(alpha, dtype=np.float64) + r_max) / 2.0
    x = np.zeros(labels.shape, dtype=np.float64)
    x = np.where(labels == FP, -mid, x)
    return np.where(labels == FN, mid, x)


#: The density floor of the reported NLL (per metre of depth error): a patch whose piece
#: got probability 0 scores -log(DENSITY_FLOOR) = 9.21 instead of being left out, so a
#: method cannot improve its mean by being certain and wrong (issue 30).
DENSITY_FLOOR = 1e-4


def floored_mean_nll(nll: np.ndarray) -> float:
    """Mean NLL over every scored patch, each capped at -log(DENSITY_FLOOR); NaN if none."""
    nll = np.asarray(nll, dtype=np.float64)
    nll = nll[~np.isnan(nll)]
    if not nll.size:
        return float("nan")
    return float(np.minimum(nll, -np.log(DENSITY_FLOOR)).mean())


def patch_nll(dist: Piecewise, labels: np.ndarray) -> np.ndarray:
    """Piecewise NLL of each labelled patch under ``dist`` (one distribution per patch,
    its central piece as wide as the label's tolerance): inf where the piece the label
    names has probability 0, NaN for unlabelled patches."""
    labels = np.asarray(labels)
    keep = np.isin(labels, (TP, TN, FP, FN))
    alpha = np.broadcast_to(np.asarray(dist.alpha, dtype=np.float64), labels.shape)
    x = label_errors(np.where(keep, labels, TN), alpha, dist.r_max)
    return np.where(keep, np.asarray(dist.nll(x), dtype=np.float64), np.nan)


def classification_rows(y_true: np.ndarray, probs: np.ndarray, split: str,
                        reference: str, nll: np.ndarray | None = None,
                        nll_inf: np.ndarray | None = None,
                        y_pred: np.ndarray | None = None) -> list[dict[str, Any]]:
    """``ivoa_classification.csv`` rows of one split against one reference: per-class
    precision / recall / F1 of the predicted class ``y_pred`` (the decision rule's,
    ``PatchClassifier.decide``; plain argmax of ``probs`` when None), AUROC / AP of the
    class probability (one vs rest) and the mean NLL of the patches of each true class
    (every patch, under :data:`DENSITY_FLOOR`, with the share that hit the floor), then
    their macro average."""
    from sklearn.metrics import precision_recall_fscore_support

    y_pred = probs.argmax(1) if y_pred is None else np.asarray(y_pred)
    labels = list(range(len(CLASSES)))
    p, r, f, s = precision_recall_fscore_support(y_true, y_pred, labels=labels, zero_division=0)
    rank = ranking_scores(y_true, probs)
    rows = []
    for k, c in enumerate(CLASSES):
        row = {"split": split, "reference": reference, "class": c, "precision": p[k],
               "recall": r[k], "f1": f[k], "support": int(s[k]), "auroc": rank[c]["auroc"],
               "ap": rank[c]["ap"]}
        if nll is not None:
            m = y_true == k
            row.update(_nll_columns(nll[m], nll_inf[m]))
        rows.append(row)
    pm, rm, fm, _ = precision_recall_fscore_support(y_true, y_pred, labels=labels,
                                                    average="macro", zero_division=0)
    macro = {"split": split, "reference": reference, "class": "macro avg", "precision": pm,
             "recall": rm, "f1": fm, "support": int(len(y_true)),
             "auroc": float(np.nanmean([rank[c]["auroc"] for c in CLASSES])),
             "ap": float(np.nanmean([rank[c]["ap"] for c in CLASSES]))}
    if nll is not None:
        macro.update(_nll_columns(nll, nll_inf))
    rows.append(macro)
    return rows


def _nll_columns(nll: np.ndarray, nll_inf: np.ndarray | None) -> dict[str, float]:
    scored = ~np.isnan(nll)
    inf = np.isinf(nll) if nll_inf is None else np.asarray(nll_inf, bool)
    n = int(scored.sum())
    return {"nll": floored_mean_nll(nll), "nll_infinite": int((inf & scored).sum()),
            "nll_infinite_share": float((inf & scored).sum() / n) if n else float("nan")}


def headline_metrics(key: str, rows: list[dict[str, Any]],
                     obstacle_rows: list[dict[str, Any]]) -> dict[str, float]:
    """The numbers tracked per split (``ivoa_<key>_*``): macro F1 and NLL, F1 / AUROC / AP
    of the failure classes, and obstacle errors per 100 m before and after introspection.
    ``rows`` are the split's classification rows against its main reference,
    ``obstacle_rows`` its two :func:`~ipr_exp.evaluation.obstacle_errors.error_rows`."""
    macro = [r for r in rows if r["class"] == "macro avg"][0]
    out = {f"ivoa_{key}_macro_f1": float(macro["f1"])}
    for r in rows:
        if r["class"] in ("FP", "FN"):
            for col in ("f1", "auroc", "ap"):
                out[f"ivoa_{key}_{r['class']}_{col}"] = float(r[col])
    out[f"ivoa_{key}_nll"] = float(macro["nll"])
    out[f"ivoa_{key}_nll_infinite"] = float(macro["nll_infinite"])
    out[f"ivoa_{key}_nll_infinite_share"] = float(macro["nll_infinite_share"])
    raw, after = obstacle_rows
    out[f"ivoa_{key}_errors_per_100m_raw"] = raw["errors_per_100m"]
    out[f"ivoa_{key}_errors_per_100m_introspection"] = after["errors_per_100m"]
    return out


__all__ = ["DENSITY_FLOOR", "classification_rows", "floored_mean_nll", "headline_metrics",
           "label_errors", "label_tolerance", "patch_nll", "ranking_scores"]
