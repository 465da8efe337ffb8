"""Atomic writes (issue 13 item 2): a reader never sees half a result or intermediate file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.report.figure_io import save_figure


def test_a_write_that_fails_midway_leaves_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "labels.npz"
    with atomic_open(path) as fh:
        np.savez(fh, y=np.arange(3))
    with pytest.raises(RuntimeError), atomic_open(path) as fh:
        np.savez(fh, y=np.arange(1000))
        raise RuntimeError("killed mid-write")
    assert np.load(path)["y"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["labels.npz"]  # no temporary left


def test_the_new_content_appears_only_when_complete(tmp_path: Path) -> None:
    path = tmp_path / "status.json"
    atomic_write_text(path, "old")
    with atomic_open(path) as fh:
        fh.write(b"new")
        assert path.read_text() == "old"  # a reader meanwhile sees the old file
    assert path.read_text() == "new"


def test_a_figure_is_saved_as_png_and_closed(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    out = save_figure(fig, tmp_path / "f.png", dpi=50)
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert not plt.fignum_exists(fig.number)
