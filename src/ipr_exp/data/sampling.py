"""Which frames of a session a stage uses: evenly spread, so a capped run still sees the
whole session (start, middle and end of a drive differ in light and scenery)."""

from __future__ import annotations

import numpy as np


def frame_indices(n: int, max_frames: int) -> np.ndarray:
    """Indices of ``max_frames`` evenly spread frames out of ``n`` (all of them when
    ``max_frames`` is 0 or at least ``n``), ascending, without repeats."""
    if max_frames <= 0 or n <= max_frames:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_frames).round().astype(int))


__all__ = ["frame_indices"]
