"""``ipr-exp experiment=ivslam profile=fast`` on the simulator's data, end to end."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest
from helpers import run_cli

pytestmark = pytest.mark.slow


def _has_simulator() -> bool:
    try:
        return importlib.util.find_spec("ipr_exp.sim.generator") is not None
    except ImportError:
        return False


@pytest.mark.skipif(not _has_simulator(), reason="ipr_exp.sim.generator cannot be imported "
                    "(the MuJoCo simulator is not in this checkout yet)")
def test_ivslam_fast_end_to_end(tmp_path: Path) -> None:
    run_cli(["experiment=ivslam", "profile=fast", f"paths.root={tmp_path}"], cwd=tmp_path)
    res = tmp_path / "results" / "fast"
    agg = pd.read_csv(res / "slam_aggregate.csv")
    assert set(agg["method"]) == {"IV-SLAM", "ORB-SLAM"}
    assert "delta_m" in agg.columns
    per = pd.read_csv(res / "slam_per_trajectory.csv")
    assert set(per["dataset"]) <= {"challenging", "easy"} and len(per) >= 2
    assert len(pd.read_csv(res / "feature_ranking.csv")) == 10
    for png in ("slam_per_trajectory", "slam_trajectories", "feature_ranking"):
        assert (res / f"{png}.png").exists()
    tums = list((res / "trajectories").rglob("*.tum"))
    assert any(p.name == "reference.tum" for p in tums) and len(tums) >= 3
    assert "IV-SLAM vs ORB-SLAM" in (res / "REPORT.md").read_text()
