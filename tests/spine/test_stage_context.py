"""The helpers every stage shares: where checkpoints go, and what a missing input says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from ipr_exp.data.errors import DataError
from ipr_exp.pipeline import StageContext


def _ctx(tmp_path: Path, part: str | None = "ivoa") -> StageContext:
    return StageContext(OmegaConf.create({}), None, tmp_path / "results",  # type: ignore[arg-type]
                        tmp_path / "work", tmp_path / "data", part=part)


def test_checkpoint_dir_is_under_the_part_and_not_created(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path)
    part = tmp_path / "work" / "ivoa"
    assert ctx.checkpoint_dir() == part / "checkpoints"
    assert ctx.checkpoint_dir("pixel_net", 2) == part / "pixel_net" / "member2"
    assert not ctx.checkpoint_dir().exists()
    assert _ctx(tmp_path, None).checkpoint_dir("x") == tmp_path / "work" / "shared" / "x"


def test_require_names_the_stage_that_writes_the_file(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path)
    path = tmp_path / "a.npz"
    with pytest.raises(DataError, match=r"a.npz: missing output of the 'perceive' stage; "
                                        r"run it first \(.*a.npz\)"):
        ctx.require(path, "perceive")
    path.write_bytes(b"")
    assert ctx.require(path, "perceive") == path


def test_load_npz_reads_every_array_relative_to_the_part(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"label/train.npz: not found; run the label "
                                                r"stage first"):
        ctx.load_npz("label/train.npz", "label")
    (ctx.part_work_dir() / "label").mkdir()
    np.savez(ctx.part_work_dir() / "label" / "train.npz", a=np.arange(3), b=np.eye(2))
    got = ctx.load_npz(Path("label") / "train.npz", "label")
    assert sorted(got) == ["a", "b"] and got["a"].tolist() == [0, 1, 2]
    # an absolute path is taken as it is
    assert sorted(ctx.load_npz(ctx.part_work_dir() / "label" / "train.npz", "label")) == ["a", "b"]
