"""Figures that several stages share (PNG, headless matplotlib)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ipr_exp.data.sequence import Sequence  # noqa: E402
from ipr_exp.report.figure_io import save_figure  # noqa: E402


def _tag_image(tags: np.ndarray, n_bits: int) -> np.ndarray:
    """Colour each pixel by its lowest set hard-case bit (black = none)."""
    cmap = plt.get_cmap("tab10")
    out = np.zeros((*tags.shape, 3))
    for bit in reversed(range(n_bits)):
        mask = ((tags >> bit) & 1).astype(bool)
        out[mask] = cmap(bit % 10)[:3]
    return out


def dataset_samples(sequences: list[Sequence], path: Path, max_rows: int = 4) -> Path:
    """Left, right, ground-truth depth, supervisory depth and tags, one row per session."""
    chosen = sequences[:max_rows]
    cols = ["left", "right", "depth (GT)", "supervisory", "hard-case tags"]
    fig, axes = plt.subplots(len(chosen), len(cols), figsize=(3.2 * len(cols), 2.6 * len(chosen)),
                             squeeze=False)
    for row, seq in enumerate(chosen):
        frame = seq[len(seq) // 2]
        vmax = np.nanpercentile(frame.depth, 95) if frame.depth is not None else 1.0
        panels = [frame.left, frame.right, frame.depth, frame.supervisory,
                  None if frame.tags is None else _tag_image(frame.tags,
                                                             len(seq.meta.get("tag_legend", {})))]
        for col, img in enumerate(panels):
            ax = axes[row, col]
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(cols[col])
            if col == 0:
                ax.set_ylabel(f"{seq.environment}/{seq.name}\n{seq.meta.get('weather', '')}")
            if img is None:
                ax.text(0.5, 0.5, "n/a", ha="center", va="center", transform=ax.transAxes)
            elif img.ndim == 2:
                ax.imshow(img, cmap="magma_r", vmin=0, vmax=vmax)
            else:
                ax.imshow(img)
    fig.tight_layout()
    save_figure(fig, path, dpi=80)
    return path
