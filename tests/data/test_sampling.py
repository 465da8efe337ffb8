"""One rule for which frames of a session a stage uses."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.data.sampling import frame_indices


@pytest.mark.parametrize(("n", "max_frames"), [(0, 0), (5, 0), (5, 5), (5, 9), (12, 4),
                                               (48, 12), (101, 7), (10, 9), (3, 2)])
def test_evenly_spread_ascending_and_unique(n: int, max_frames: int) -> None:
    idx = frame_indices(n, max_frames)
    expected = (list(range(n)) if max_frames <= 0 or max_frames >= n else
                sorted({int(round(i)) for i in np.linspace(0, n - 1, max_frames)}))
    assert idx.tolist() == expected
    assert idx.dtype.kind == "i"
    if 0 < max_frames < n:
        assert idx[0] == 0 and idx[-1] == n - 1 and len(idx) <= max_frames
