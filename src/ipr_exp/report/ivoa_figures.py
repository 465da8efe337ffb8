"""Figures of the IVOA evaluation: confusion matrices, qualitative frames, failure clusters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ipr_exp.labelers.cross_sensor import CLASSES  # noqa: E402
from ipr_exp.report.figure_io import save_figure  # noqa: E402

#: Class colours: TP blue, TN green, FP red, FN orange.
COLOURS = np.array([[0.2, 0.4, 1.0], [0.2, 0.8, 0.2], [1.0, 0.1, 0.1], [1.0, 0.6, 0.0]])


def confusion_figure(confusions: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """Row-normalised confusion matrices (rows = truth) with counts, one panel per split."""
    from sklearn.metrics import confusion_matrix

    n = max(1, len(confusions))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    for ax, (name, (yt, yp)) in zip(axes[0], confusions.items(), strict=False):
        cm = confusion_matrix(yt, yp, labels=list(range(len(CLASSES))))
        norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(CLASSES)):
            for j in range(len(CLASSES)):
                ax.text(j, i, f"{norm[i, j]:.2f}\n({cm[i, j]})", ha="center", va="center",
                        fontsize=8, color="white" if norm[i, j] > 0.5 else "black")
        ax.set_xticks(range(len(CLASSES)), CLASSES)
        ax.set_yticks(range(len(CLASSES)), CLASSES)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true (ground truth)")
        ax.set_title(f"{name}")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def precision_recall_figure(curves: dict[str, tuple[np.ndarray, np.ndarray]],
                            path: Path) -> Path:
    """Precision-recall of p(FP) and p(FN), one vs rest, one panel per split.

    The dotted line of each class is its prevalence: the precision of guessing.
    """
    from sklearn.metrics import average_precision_score, precision_recall_curve

    n = max(1, len(curves))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    for ax, (name, (yt, probs)) in zip(axes[0], curves.items(), strict=False):
        for c in (CLASSES.index("FP"), CLASSES.index("FN")):
            pos = yt == c
            if not pos.any() or pos.all():
                continue
            prec, rec, _ = precision_recall_curve(pos, probs[:, c])
            ap = average_precision_score(pos, probs[:, c])
            ax.plot(rec, prec, color=COLOURS[c], label=f"{CLASSES[c]} (AP {ap:.2f})")
            ax.axhline(pos.mean(), color=COLOURS[c], ls=":", lw=1)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        ax.set_title(name)
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def _overlay(image: np.ndarray, pred: np.ndarray, grid: Any) -> np.ndarray:
    """Colour the stride-sized centre cell of each patch by its predicted class."""
    out = image.astype(np.float32) / 255.0
    tint = np.zeros_like(out)
    alpha = np.zeros(out.shape[:2], np.float32)
    half = grid.stride // 2
    for (u0, v0, u1, v1), c in zip(grid.boxes, pred, strict=True):
        cu, cv = (u0 + u1) // 2, (v0 + v1) // 2
        sl = (slice(max(cv - half, 0), cv + half + 1), slice(max(cu - half, 0), cu + half + 1))
        tint[sl] = COLOURS[c]
        alpha[sl] = 0.45
    return out * (1 - alpha[..., None]) + tint * alpha[..., None]


def qualitative_figure(frames: list[dict[str, Any]], path: Path) -> Path:
    """Per split: the frame with most predicted failures, patches coloured by predicted
    class over the image, and the SGBM obstacle grid in front of the robot below."""
    n = max(1, len(frames))
    fig, axes = plt.subplots(2, n, figsize=(4.6 * n, 7.0), squeeze=False)
    for col, f in enumerate(frames):
        ax = axes[0, col]
        ax.imshow(_overlay(f["image"], f["pred"], f["grid"]))
        ax.set_title(f"{f['split']} {f['title']}: predicted class", fontsize=9)
        ax.axis("off")
        g = f["obstacles"]
        cells = g.cells[::-1]  # far rows on top
        rgb = np.full((*cells.shape, 3), 0.6)
        rgb[cells == 0] = (0.3, 0.8, 0.3)
        rgb[cells == 1] = (0.9, 0.2, 0.2)
        ax = axes[1, col]
        n_fwd, n_lat = cells.shape
        ax.imshow(rgb, extent=(n_lat / 2 * g.cell_m, -n_lat / 2 * g.cell_m, 0, n_fwd * g.cell_m))
        ax.set_xlabel("lateral (m, left +)")
        ax.set_ylabel("forward (m)")
        ax.set_title("obstacle grid (SGBM): red occupied, green free", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=COLOURS[k]) for k in range(len(CLASSES))]
    fig.legend(handles, CLASSES, loc="upper center", ncol=4)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    save_figure(fig, path, dpi=90)
    return path


def tsne_figure(result: Any, path: Path, samples: int = 6) -> Path:
    """t-SNE of failure embeddings coloured by cluster, with sample patches per cluster
    (``result``: an ``evaluation.clustering.ClusterResult``)."""
    k = max(1, result.k)
    fig = plt.figure(figsize=(11, max(4.0, 1.2 * k + 1)))
    ax = fig.add_axes((0.05, 0.1, 0.5, 0.8))
    cmap = plt.get_cmap("tab10")
    for c in range(k):
        m = result.assignment == c
        ax.scatter(result.xy[m, 0], result.xy[m, 1], s=8, color=cmap(c % 10), label=f"{c}")
    ax.legend(title="cluster", fontsize=8)
    ax.set_title("predicted failures (FP/FN): t-SNE of the classifier's embedding")
    ax.set_xticks([])
    ax.set_yticks([])
    rng = np.random.default_rng(0)
    rows = result.table.set_index("cluster") if len(result.table) else None
    for c in range(k):
        idx = np.flatnonzero(result.assignment == c)
        pick = rng.choice(idx, min(samples, len(idx)), replace=False) if len(idx) else []
        for s, i in enumerate(pick):
            a = fig.add_axes((0.6 + s * 0.065, 0.9 - (c + 1) * 0.8 / k, 0.06, 0.8 / k * 0.9))
            a.imshow(result.patches[i])
            a.axis("off")
            if s == 0 and rows is not None and c in rows.index:
                r = rows.loc[c]
                src = r["dominant_source"] or "no local tag"
                a.set_title(f"{c}: {src} ({r['purity']:.2f})", fontsize=7,
                            loc="left")
    save_figure(fig, path, dpi=90)
    return path
