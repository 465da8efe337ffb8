"""Paper-scale rendering in shards: multirun jobs fill one folder with the same bytes."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import run_cli, sim_data

pytestmark = pytest.mark.slow


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_two_shards_in_parallel_give_the_unsharded_dataset(fast_run: Path,
                                                           tmp_path: Path) -> None:
    run_cli(["-m", "stages=[simulate]", "profile=fast", "sim.num_shards=2", "sim.shard=0,1",
             "sim.workers=1", "hydra/launcher=local", f"paths.root={tmp_path}"], cwd=tmp_path)
    sharded = _files(sim_data(tmp_path))
    whole = _files(sim_data(fast_run))
    assert sharded.keys() == whole.keys()
    differing = [k for k in whole if whole[k] != sharded[k]]
    assert not differing, f"{len(differing)} files differ, e.g. {differing[:3]}"
