"""The pose oracle: an edge's cost is its normalised chi2 at the true motion since the last
tracked frame, so a static point costs 0 whatever the map's drift and a point that moved
costs 1; the tracker reads it for every pose optimisation's edges, its log and keyframes."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.street_scene import write_street_session
from ipr_exp.evaluation import slam_runs
from ipr_exp.evaluation.slam_run_store import job_key
from ipr_exp.introspection.pose_oracle import PoseOracle
from ipr_exp.perception.vslam import SlamSettings, StereoSlam
from ipr_exp.perception.vslam.backend import project_stereo

INTR = (100.0, 100.0, 50.0, 50.0, 0.5)


def _drift() -> np.ndarray:
    """A rigid error of the whole estimate (the map and the last pose alike)."""
    c, s = np.cos(0.3), np.sin(0.3)
    D = np.eye(4)
    D[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    D[:3, 3] = [4.0, -1.0, 7.0]
    return D


def test_a_static_point_costs_nothing_under_any_drift_and_a_moved_one_costs_one() -> None:
    poses = np.repeat(np.eye(4)[None], 3, axis=0)
    poses[:, 2, 3] = [0.0, 1.0, 2.0]  # 1 m forward per frame
    X = np.array([[1.0, 0.5, 10.0], [-1.0, 0.0, 12.0], [0.5, -0.5, 9.0]])
    obs, _ = project_stereo(poses[2], X, *INTR)  # what frame 2 sees of the true points
    obs[1, :2] += 3.0  # point 1 moved: seen 3 px right of where it was mapped
    D = _drift()
    X_est = X @ D[:3, :3].T + D[:3, 3]  # the map, as drifted as the last pose
    oracle = PoseOracle(poses)
    c = oracle.edge_costs(2, 1, D @ poses[1], X_est, obs, np.ones(3), INTR)
    assert c == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    # 0.3 px off (chi2 0.18, under the 3-dof median) is still 0; 1.5 px is in between
    obs2 = obs.copy()
    obs2[0, :2] += 0.3
    obs2[2, :2] += 1.5  # chi2 = 2 x 1.5^2 = 4.5: (4.5 - 2.366) / (11.345 - 2.366)
    c2 = oracle.edge_costs(2, 1, D @ poses[1], X_est, obs2, np.ones(3), INTR)
    assert c2 == pytest.approx([0.0, 1.0, (4.5 - 2.366) / (11.345 - 2.366)], abs=1e-3)
    # the feature's octave sigma whitens the residual as the back end does
    c3 = oracle.edge_costs(2, 1, D @ poses[1], X_est, obs, np.full(3, 4.0), INTR)
    assert c3[1] == pytest.approx(0.0)  # 3 px at sigma 4 is within the noise
    assert oracle.edge_costs(2, 1, poses[1], X[:0], obs[:0], np.ones(0), INTR).shape == (0,)
    with pytest.raises(ValueError, match=r"\(N, 4, 4\)"):
        PoseOracle(np.eye(4))


class _Constant:
    """An edge oracle giving every edge the same cost (the tracker's wiring under test)."""

    def __init__(self, cost: float) -> None:
        self.cost, self.calls = cost, 0

    def edge_costs(self, index, last_index, T_last, points_w, obs, sigmas, intr):
        self.calls += 1
        assert last_index < index
        return np.full(len(points_w), self.cost)


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    root = tmp_path_factory.mktemp("street")
    return load_sequence(write_street_session(root / "s000", 12, 320, 240, seed=3))


def _run(seq, oracle=None) -> StereoSlam:
    from helpers import run_slam

    return run_slam(seq, oracle=oracle)


def test_the_tracker_reads_the_edge_costs_into_its_logs_and_keyframes(seq) -> None:
    orb = _run(seq)
    zero = _Constant(0.0)
    same = _run(seq, zero)
    assert zero.calls > 0
    for a, b in zip(orb.logs, same.logs, strict=True):  # cost 0 is ORB-SLAM exactly
        assert (a.T_wc is None) == (b.T_wc is None)
        if a.T_wc is not None:
            np.testing.assert_array_equal(a.T_wc, b.T_wc)
    half = _run(seq, _Constant(0.5))
    tracked = [fl for fl in half.logs if fl.event == "tracked"]
    assert tracked and all(np.all(fl.cost == 0.5) for fl in tracked)
    theta = SlamSettings().theta_max * 0.5 / 1.5
    kfs = [kf for kf in half.map.keyframes.values() if kf.frame_index > 0]
    assert kfs, "no keyframe after the first one"
    for kf in kfs:  # the matched features' thresholds; new points keep theta_max
        assert np.isclose(kf.huber, theta).any()
        assert np.all(np.isclose(kf.huber, theta) | np.isclose(kf.huber, SlamSettings().theta_max))


def test_the_pose_oracle_row_runs_on_reference_poses_and_changes_the_job_key(seq) -> None:
    job = slam_runs.SessionJob(0, "challenging", "street/s000", seq,
                               slam_runs.Perturbation(0), SlamSettings(), 1.0)
    with_oracle = slam_runs.SessionJob(0, "challenging", "street/s000", seq,
                                       slam_runs.Perturbation(0), SlamSettings(), 1.0,
                                       pose_oracle=True, keep_logs=True)
    assert job_key(job) != job_key(with_oracle)
    runs = slam_runs.run_job(with_oracle)
    assert [r.method for r in runs] == [slam_runs.ORB_SLAM, slam_runs.POSE_ORACLE]
    orb, oracle = runs
    # a static, textured street: the true motion explains most edges (cost 0), not all
    cost = np.concatenate([fl.cost for fl in oracle.logs if fl.event == "tracked"])
    assert 0.5 < np.mean(cost == 0) < 1.0
    assert not np.any(np.concatenate([fl.cost for fl in orb.logs if len(fl.cost)]))
    assert oracle.frames_tracked >= orb.frames_tracked
    assert _drift_m(oracle, seq) <= _drift_m(orb, seq) + 0.01


def _drift_m(run, seq) -> float:
    """The largest position error of a tracked frame relative to the first one (the
    sub-trajectory is too short for the RPE's 1.3 m floor)."""
    fl = [f for f in run.logs if f.T_wc is not None and f.map_id == run.logs[0].map_id]
    T0, P0 = fl[0].T_wc, seq.poses[fl[0].index]
    return max(float(np.linalg.norm((np.linalg.inv(T0) @ f.T_wc)[:3, 3]
                                    - (np.linalg.inv(P0) @ seq.poses[f.index])[:3, 3]))
               for f in fl)


def test_cost_recognition_scores_the_learned_cost_against_the_oracles() -> None:
    from ipr_exp.evaluation.cost_recognition import recognition_row, recognition_table

    oracle = np.array([0.0, 0.1, 0.6, 1.0, np.nan])
    good = recognition_row("d", oracle, np.array([0.1, 0.2, 0.7, 0.9, 0.5]))
    assert good["edges"] == 4 and good["oracle_high_share"] == pytest.approx(0.5)
    assert good["learned_auroc"] == pytest.approx(1.0)
    assert good["learned_spearman"] == pytest.approx(1.0)
    bad = recognition_row("d", oracle, np.array([0.9, 0.8, 0.2, 0.1, 0.0]))
    assert bad["learned_auroc"] == pytest.approx(0.0)
    flat = recognition_row("d", oracle, np.full(5, 0.3))
    assert flat["learned_auroc"] == pytest.approx(0.5) and np.isnan(flat["learned_spearman"])
    assert np.isnan(recognition_row("d", np.zeros(3), np.ones(3))["learned_auroc"])
    t = recognition_table({"a": [(oracle[:2], np.zeros(2)), (oracle[2:4], np.ones(2))],
                           "b": []})
    assert list(t["dataset"]) == ["a"] and t["learned_auroc"].iloc[0] == pytest.approx(1.0)
