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
    assert set(agg["method"]) == {"IV-SLAM", "ORB-SLAM", "IV-SLAM (pose oracle)"}
    assert "delta_m" in agg.columns and (agg["repeats"] == 2).all()
    iv = agg[agg["method"] != "ORB-SLAM"]
    for stem in ("trans_err", "rot_err", "failures", "mdbf"):
        # every IV-SLAM row has its paired difference inside its interval
        assert (iv[f"{stem}_diff_ci_low"] <= iv[f"{stem}_diff"] + 1e-9).all()
        assert (iv[f"{stem}_diff"] <= iv[f"{stem}_diff_ci_high"] + 1e-9).all()
    assert agg.loc[agg["method"] == "ORB-SLAM", "trans_err_diff"].isna().all()
    per = pd.read_csv(res / "slam_per_trajectory.csv")
    assert set(per["dataset"]) <= {"challenging", "easy"} and len(per) >= 2
    assert sorted(set(per["repeat"])) == [0, 1]
    # the SLAM test bed's session is a challenging test session of its own name
    assert "city_tb_s000" in set(per.loc[per["dataset"] == "challenging", "trajectory"])
    # repeat 1 starts a frame later: it sees one frame fewer
    orb = per[per["method"] == "ORB-SLAM"].set_index(["trajectory", "repeat"])["frames"]
    assert all(orb[(t, 1)] == orb[(t, 0)] - 1 for t, _ in orb.index)
    assert len(pd.read_csv(res / "feature_ranking.csv")) == 10
    # the pose oracle logged a cost in [0, 1] on every dataset's edges, some of them bad
    recog = pd.read_csv(res / "slam_cost_recognition.csv").set_index("dataset")
    assert set(recog.index) == set(agg["dataset"]) and (recog["edges"] > 0).all()
    assert recog["oracle_mean"].between(0, 1).all()
    assert (recog.loc["challenging", "oracle_high_share"] > 0)
    for png in ("slam_per_trajectory", "slam_trajectories", "feature_ranking"):
        assert (res / f"{png}.png").exists()
    tums = list((res / "trajectories").rglob("*.tum"))
    assert any(p.name == "reference.tum" for p in tums) and len(tums) >= 3
    report = (res / "REPORT.md").read_text()
    assert "IV-SLAM vs ORB-SLAM" in report and "Paired differences to ORB-SLAM" in report
    assert (res / "slam_paired_differences.png").stat().st_size > 0
