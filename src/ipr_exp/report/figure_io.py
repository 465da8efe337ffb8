"""Writing a figure: one PNG, written atomically, the figure closed (figures are many and
matplotlib keeps every open one in memory)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ipr_exp.atomic_io import atomic_open


def save_figure(fig: Any, path: Path, dpi: int) -> Path:
    """Save ``fig`` as PNG at ``path`` (readers never see half a file) and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_open(Path(path)) as fh:
            fig.savefig(fh, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)
