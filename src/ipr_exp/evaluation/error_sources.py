"""What may have caused a patch's error: SGBM's blind band and the simulator's hard-case
tags, as the share of the patch each covers. The failure clusters are named after them."""

from __future__ import annotations

import numpy as np

from ipr_exp.perception.obstacles import PatchGrid

#: Error source of patches in SGBM's blind band; listed before the simulator's hard-case
#: tags, so it wins a tie with a frame-wide tag such as low_light.
BLIND_BAND = "sgbm_blind_band"


def tag_fractions(tags: np.ndarray | None, grid: PatchGrid, bits: list[int]) -> np.ndarray:
    """(patches, bits) share of each patch's pixels carrying each hard-case tag bit;
    zeros where the data has no tags."""
    if tags is None or not bits:
        return np.zeros((len(grid), len(bits)), np.float16)
    return np.stack([grid.windows(((tags >> b) & 1).astype(np.float32)).mean(axis=1)
                     for b in bits], axis=1).astype(np.float16)


def blind_band_frac(grid: PatchGrid, num_disparities: int) -> np.ndarray:
    """Share of each patch inside SGBM's blind band: the left ``num_disparities`` columns,
    where it searches no disparity and so never sees an obstacle (a sure FN source)."""
    b = grid.boxes
    inside = np.clip(num_disparities - b[:, 0], 0, b[:, 2] - b[:, 0])
    return (inside / (b[:, 2] - b[:, 0])).astype(np.float32)


__all__ = ["BLIND_BAND", "blind_band_frac", "tag_fractions"]
