"""Figures of the learned-stereo experiment: F's learning curve, the failure-prediction
sparsification, reliability and qualitative figures, and the compute cost. They draw what
``evaluation/`` scored (duck-typed: the curves' dataclasses are read by attribute)."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ipr_exp.report.figure_io import save_figure  # noqa: E402


def reliability_figure(curves: dict[str, dict[str, Any]], path: str) -> None:
    """One panel per method; a line per split (ID, OOD) against the diagonal."""
    methods = list(curves)
    cols = min(3, len(methods))
    rows = int(np.ceil(len(methods) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.4 * rows), squeeze=False)
    for ax, method in zip(axes.flat, methods, strict=False):
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
        for split, rel in curves[method].items():
            ok = rel.counts > 0
            ax.plot(rel.predicted[ok], rel.observed[ok], marker="o", ms=3, label=split)
        ax.set_title(method, fontsize=10)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("predicted p(failure)")
        ax.set_ylabel("observed failure rate")
        ax.legend(fontsize=8, loc="upper left")
    for ax in list(axes.flat)[len(methods):]:
        ax.axis("off")
    fig.suptitle("Reliability of predicted depth failures (|error| > tau)", fontsize=11)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


GREEN = np.array([0.1, 0.8, 0.1])


RED = np.array([0.9, 0.1, 0.1])


BLUE = np.array([0.15, 0.3, 0.95])


def overlay(image: np.ndarray, failure: np.ndarray, in_range: np.ndarray,
            alpha: float = 0.5) -> np.ndarray:
    """Colour the image: green predicted correct, red predicted failure, blue out of range."""
    img = image.astype(np.float64) / 255.0
    colour = np.where(failure[..., None], RED, GREEN)
    colour = np.where(in_range[..., None], colour, BLUE)
    return (1 - alpha) * img + alpha * colour


def qualitative_figure(panels: list[dict], path: str) -> None:
    """Rows: ground-truth failures then each method; one column per sample frame.

    ``panels``: one dict per column with ``title``, ``image`` (H,W,3 uint8), ``in_range``
    (H,W bool) and ``rows``: {row name: (H,W) bool failure map}.
    """
    names = list(panels[0]["rows"])
    fig, axes = plt.subplots(len(names), len(panels),
                             figsize=(3.3 * len(panels), 2.5 * len(names)), squeeze=False)
    for j, panel in enumerate(panels):
        for i, name in enumerate(names):
            ax = axes[i, j]
            ax.imshow(overlay(panel["image"], panel["rows"][name], panel["in_range"]))
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
            if i == 0:
                ax.set_title(panel["title"], fontsize=9)
    fig.suptitle("Depth failures: green predicted correct, red predicted failure, "
                 "blue out of range", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def sparsification_figure(curves: dict[str, dict[str, Any]], path: str) -> None:
    """One panel per split (ID, OOD): every method's curve and the oracle (dashed)."""
    splits = sorted({s for per in curves.values() for s in per})
    fig, axes = plt.subplots(1, len(splits), figsize=(5.2 * len(splits), 4.0), squeeze=False)
    for ax, split in zip(axes.flat, splits, strict=True):
        oracle_drawn = False
        for method, per in curves.items():
            if split not in per:
                continue
            sp = per[split]
            ax.plot(100 * sp.fractions, sp.method, lw=1.4,
                    label=f"{method} (AUSE {sp.ause:.2f})")
            if not oracle_drawn:
                ax.plot(100 * sp.fractions, sp.oracle, "k--", lw=1.0, label="oracle")
                oracle_drawn = True
        ax.set_title(f"Sparsification, {split}", fontsize=10)
        ax.set_xlabel("most uncertain pixels removed (%)")
        ax.set_ylabel("mean |depth error| of the rest (m)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def cost_figure(rows: list[dict[str, Any]], path: str) -> None:
    """Bars of per-frame time and peak memory per method (log scale), with spreads."""
    names = [r["method"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    x = np.arange(len(rows))
    axes[0].bar(x - 0.2, [r["time_ms"] for r in rows], 0.4,
                yerr=[r["time_ms_std"] for r in rows], label="extra beyond F's pass")
    axes[0].bar(x + 0.2, [r["total_time_ms"] for r in rows], 0.4,
                yerr=[r["total_time_ms_std"] for r in rows], label="perception + uncertainty")
    axes[0].set_ylabel("time per frame (ms)")
    axes[1].bar(x - 0.2, [max(r["memory_mb"], 1e-3) for r in rows], 0.4,
                label="extra beyond F's pass")
    axes[1].bar(x + 0.2, [max(r["total_memory_mb"], 1e-3) for r in rows], 0.4,
                label="perception + uncertainty")
    axes[1].set_ylabel("peak memory (MB)")
    for ax in axes:
        ax.set_xticks(x, names)
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    fig.suptitle(f"Compute cost per frame ({rows[0]['device']})", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def learning_curve_figure(curves: dict[str, list[dict[str, float]]], path: str,
                          val_sessions: list[str]) -> None:
    """One line per Ensemble member (member 0 is F), EPE and bad-2 side by side."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for member, rows in curves.items():
        if not rows:
            continue
        ep = [r["epoch"] + 1 for r in rows]
        axes[0].plot(ep, [r["val_epe_px"] for r in rows], marker="o", ms=3, label=member)
        axes[1].plot(ep, [100 * r["val_bad_2"] for r in rows], marker="o", ms=3,
                     label=member)
    axes[0].set_ylabel("validation EPE (px)")
    axes[1].set_ylabel("validation bad-2 (%)")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    fig.suptitle("GA-Net-like F, held-out training session(s): " + ", ".join(val_sessions),
                 fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
