"""Clustering of predicted perception failures in the introspection function's embedding.

The paper clustered the embeddings of patches predicted to fail (k-means, shown with
t-SNE) and could only eyeball what each cluster was. The simulator tags every pixel
with its hard case, so here each cluster gets a *dominant source* and a *purity*: the
share of its patches whose own dominant local tag is that source. Only local tags are
sources: a frame-wide condition (``frame_wide_tags``, e.g. night) covers every patch of its
frames and would win every cluster of them, so it gets its own column (the share of the
cluster's patches under it), and a patch under no local tag has no source ("none" is never
a cluster's source; such patches count against purity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ipr_exp.labelers.cross_sensor import CLASSES, FN, FP

NO_SOURCE = "none"


@dataclass
class ClusterResult:
    table: pd.DataFrame     # cluster, size, dominant_source, purity, ...
    assignment: np.ndarray  # (N,) cluster id per clustered patch
    xy: np.ndarray          # (N, 2) t-SNE coordinates
    patches: np.ndarray     # (N, s, s, 3) the clustered patches
    k: int


def patch_sources(tag_frac: np.ndarray, tag_names: list[str], min_frac: float,
                  frame_wide: tuple[str, ...] = ()) -> np.ndarray:
    """Each patch's dominant local hard case: the local tag (not in ``frame_wide``)
    covering most of it, if >= ``min_frac``; else NO_SOURCE."""
    local = [i for i, t in enumerate(tag_names) if t not in frame_wide]
    if tag_frac.size == 0 or not local:
        return np.full(len(tag_frac), NO_SOURCE, dtype=object)
    frac = tag_frac[:, local]
    names = np.array([tag_names[i] for i in local], dtype=object)[frac.argmax(axis=1)]
    return np.where(frac.max(axis=1) >= min_frac, names, NO_SOURCE)


def choose_k(emb: np.ndarray, k_min: int, k_max: int, seed: int) -> int:
    """k with the best silhouette score over [k_min, k_max] (bounded by the sample count)."""
    from sklearn.cluster import KMeans
    from sklearn.metrics import silhouette_score

    best_k, best = k_min, -np.inf
    for k in range(k_min, min(k_max, len(emb) - 1) + 1):
        labels = KMeans(k, n_init=4, random_state=seed).fit_predict(emb)
        if len(np.unique(labels)) < 2:
            continue
        s = silhouette_score(emb, labels, sample_size=min(len(emb), 2000), random_state=seed)
        if s > best:
            best_k, best = k, s
    return best_k


def cluster_failures(emb: np.ndarray, patches: np.ndarray, tag_frac: np.ndarray,
                     tag_names: list[str], pred: np.ndarray, truth: np.ndarray,
                     split: np.ndarray, seed: int = 0, k: int = 0, k_min: int = 2,
                     k_max: int = 6, max_points: int = 1500, min_tag_frac: float = 0.1,
                     perplexity: float = 30.0, frame_wide_tags: tuple[str, ...] | list[str] = ()
                     ) -> ClusterResult:
    """k-means (k given, or by silhouette when 0) plus t-SNE of failure embeddings."""
    frame_wide = tuple(t for t in frame_wide_tags if t in tag_names)
    from sklearn.cluster import KMeans
    from sklearn.manifold import TSNE
    from sklearn.preprocessing import StandardScaler

    rng = np.random.default_rng(seed)
    n = len(emb)
    keep = np.sort(rng.choice(n, max_points, replace=False)) if n > max_points else np.arange(n)
    emb, patches, tag_frac = emb[keep], patches[keep], tag_frac[keep]
    pred, truth, split = pred[keep], truth[keep], split[keep]
    z = StandardScaler().fit_transform(emb.astype(np.float64))
    z = np.nan_to_num(z)
    if len(z) < 3:
        k, assign = 1, np.zeros(len(z), int)
    else:
        k = int(k) if k else choose_k(z, k_min, k_max, seed)
        k = max(1, min(k, len(z)))
        assign = KMeans(k, n_init=10, random_state=seed).fit_predict(z)
    if len(z) > 3:
        xy = TSNE(2, perplexity=min(perplexity, (len(z) - 1) / 3), init="pca",
                  random_state=seed).fit_transform(z)
    else:
        xy = np.zeros((len(z), 2))
    sources = patch_sources(tag_frac, tag_names, min_tag_frac, frame_wide)
    wide_cols = [f"{t}_frac" for t in frame_wide]
    rows = []
    for c in range(k):
        m = assign == c
        if not m.any():
            continue
        sourced = sources[m][sources[m] != NO_SOURCE].astype(str)
        names, counts = np.unique(sourced, return_counts=True)
        row = {"cluster": c, "size": int(m.sum()),
               "dominant_source": names[counts.argmax()] if len(names) else "",
               "purity": float(counts.max() / m.sum()) if len(names) else 0.0,
               "sourced_frac": float(len(sourced) / m.sum()),
               "pred_FP_frac": float((pred[m] == FP).mean()),
               "true_failure_frac": float(np.isin(truth[m], (FP, FN)).mean()),
               "ood_frac": float((split[m] == "OOD").mean())}
        for t, col in zip(frame_wide, wide_cols, strict=True):
            row[col] = float((tag_frac[m, tag_names.index(t)] >= min_tag_frac).mean())
        rows.append(row)
    table = pd.DataFrame(rows, columns=["cluster", "size", "dominant_source", "purity",
                                        "sourced_frac", *wide_cols, "pred_FP_frac",
                                        "true_failure_frac", "ood_frac"])
    return ClusterResult(table, assign, xy, patches, k)


__all__ = ["CLASSES", "ClusterResult", "choose_k", "cluster_failures", "patch_sources"]
