"""SLAM metrics against evo itself on a constructed trajectory, the combination rule, TUM."""

from __future__ import annotations

import numpy as np
import pytest
from evo.core import metrics
from evo.core.metrics import PoseRelation, Unit
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface
from scipy.spatial.transform import Rotation

from ipr_exp.evaluation import feature_ranking, slam_metrics
from ipr_exp.labelers.gt_reprojection import gt_reprojection_errors


def _traj(n: int, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    gt = np.repeat(np.eye(4)[None], n, axis=0)
    for i in range(n):
        gt[i, :3, :3] = Rotation.from_rotvec([0, 0.02 * i, 0]).as_matrix()
        gt[i, :3, 3] = [np.sin(0.05 * i), 0, 0.5 * i]
    est = gt.copy()
    est[:, :3, 3] += np.cumsum(rng.normal(0, noise, (n, 3)), axis=0)
    return est, gt, 0.1 * np.arange(n)


def test_rpe_agrees_with_evo() -> None:
    est, gt, t = _traj(80, 0.01, 0)
    ours = slam_metrics.rpe(est, gt, t, 5.0)
    assert ours is not None
    ref = PoseTrajectory3D(poses_se3=list(gt), timestamps=t)
    e = PoseTrajectory3D(poses_se3=list(est), timestamps=t)
    e.align(ref)
    m = metrics.RPE(PoseRelation.translation_part, delta=5.0, delta_unit=Unit.meters,
                    all_pairs=True, pairs_from_reference=True)
    m.process_data((ref, e))
    assert ours.trans_rmse_m == pytest.approx(m.get_statistic(metrics.StatisticsType.rmse))
    row = slam_metrics.trajectory_metrics([(est, gt, t)], failures=0, delta_m=5.0)
    assert row["trans_err_pct"] == pytest.approx(100 * ours.trans_rmse_m / 5.0)
    assert row["distance_m"] == pytest.approx(slam_metrics.path_length(gt))


def test_short_subtrajectories_are_skipped_and_rmse_is_length_weighted() -> None:
    est, gt, t = _traj(80, 0.01, 1)
    short = (est[:2], gt[:2], t[:2])  # 0.5 m < 1.3 m
    assert slam_metrics.rpe(*short, 2.0) is None
    assert slam_metrics.combine_rmse([1.0, 2.0], [1.0, 3.0]) == pytest.approx(np.sqrt(13 / 4))
    row = slam_metrics.trajectory_metrics([(est, gt, t), short], failures=1, delta_m=5.0)
    assert row["subtrajectories"] == 2 and row["failures"] == 1
    assert row["evaluated_m"] < row["distance_m"]
    agg = slam_metrics.aggregate([row, row], 5.0)
    assert agg["mdbf_m"] == pytest.approx(2 * row["distance_m"] / 2)
    assert agg["trans_err_pct"] == pytest.approx(row["trans_err_pct"])


def test_tum_file_round_trips_through_evo(tmp_path) -> None:
    est, _, t = _traj(10, 0.0, 2)
    path = slam_metrics.write_tum(tmp_path / "a" / "000.tum", est, t)
    back = file_interface.read_tum_trajectory_file(str(path))
    assert np.allclose(back.positions_xyz, est[:, :3, 3])
    assert np.allclose(back.timestamps, t)


def test_feature_ranking_curves() -> None:
    rng = np.random.default_rng(0)
    err = rng.exponential(1.0, 500)
    cost = err / err.max() + rng.normal(0, 0.05, 500)  # informative prediction
    tab = feature_ranking.ranking_table(err, cost, shuffles=1000)
    assert list(tab.columns) == ["top_pct", "random", "introspection", "ideal", "gap_closed"]
    assert 0.3 < tab["gap_closed"].iloc[0] < 1.0  # informative, not perfect
    assert tab["random"].iloc[0] == pytest.approx(err.mean(), rel=0.1)
    assert (tab["ideal"] <= tab["introspection"] + 1e-12).all()
    assert tab["introspection"].iloc[0] < tab["random"].iloc[0]
    assert tab["introspection"].iloc[-1] == pytest.approx(err.mean())
    assert feature_ranking.ranking_table(np.zeros(0), np.zeros(0)).empty


def test_flat_prediction_ranks_like_random() -> None:
    err = np.sort(np.random.default_rng(1).exponential(1.0, 2000))  # log order = ideal order
    tab = feature_ranking.ranking_table(err, np.zeros(2000), shuffles=200)
    assert tab["introspection"].iloc[0] == pytest.approx(tab["random"].iloc[0], rel=0.2)
    assert abs(tab["gap_closed"].iloc[0]) < 0.1
    ideal = feature_ranking.ranking_table(err, err, shuffles=50)
    assert ideal["gap_closed"].iloc[0] == pytest.approx(1.0)


def test_frame_oracle_bounds_what_a_per_image_cost_can_close() -> None:
    """Errors set by their frame: the oracle nears ideal. The same errors shuffled across
    frames (noise with no frame level): the oracle ranks like random."""
    rng = np.random.default_rng(2)
    frames = np.repeat(np.arange(100), 30)
    level = rng.exponential(1.0, 100)[frames]
    err = level + rng.normal(0, 0.05, len(frames)).clip(-0.04, None)
    assert feature_ranking.frame_oracle(np.array([1.0, 3.0, 5.0]), np.array([0, 0, 1])) \
        == pytest.approx([3.0, 1.0, 3.0])  # leave-one-out; a lone feature gets the mean
    tab = feature_ranking.ranking_table(err, np.zeros(len(err)), 100, frames=frames)
    assert list(tab.columns[-2:]) == ["frame_oracle", "frame_oracle_gap_closed"]
    assert tab["frame_oracle_gap_closed"].iloc[0] > 0.9
    assert abs(tab["gap_closed"].iloc[0]) < 0.1
    noise = feature_ranking.ranking_table(rng.permutation(err), np.zeros(len(err)), 100,
                                          frames=frames)
    assert abs(noise["frame_oracle_gap_closed"].iloc[0]) < 0.1
    empty = feature_ranking.ranking_table(np.zeros(0), np.zeros(0), frames=np.zeros(0))
    assert empty.empty and "frame_oracle_gap_closed" in empty


def test_label_oracle_closes_what_the_chi2_knows() -> None:
    """A chi2 that tracks the error closes most of the gap; an unrelated one none of it."""
    rng = np.random.default_rng(3)
    err = rng.exponential(1.0, 3000)
    tab = feature_ranking.ranking_table(err, np.zeros(3000), 100,
                                        chi2=err ** 2 + rng.normal(0, 0.1, 3000))
    assert list(tab.columns[-2:]) == ["label_oracle", "label_oracle_gap_closed"]
    assert tab["label_oracle_gap_closed"].iloc[0] > 0.8
    noise = feature_ranking.ranking_table(err, np.zeros(3000), 100, frames=np.zeros(3000),
                                          chi2=rng.exponential(1.0, 3000))
    assert abs(noise["label_oracle_gap_closed"].iloc[0]) < 0.1
    assert list(noise.columns[-4:]) == ["frame_oracle", "frame_oracle_gap_closed",
                                        "label_oracle", "label_oracle_gap_closed"]


def test_tag_oracle_closes_what_the_hard_case_explains() -> None:
    """Errors set by a feature's hard case (a few tag sets, each its own level): the tag
    oracle nears ideal; the same errors under unrelated tags (many sets, so that chance
    differences between their means stay small): it ranks like random."""
    rng = np.random.default_rng(4)
    tags = rng.choice(np.array([0, 1, 2, 5, 64]), 4000)
    level = {0: 0.5, 1: 4.0, 2: 1.0, 5: 8.0, 64: 2.0}
    err = np.array([level[t] for t in tags]) * rng.uniform(0.95, 1.05, len(tags))
    tab = feature_ranking.ranking_table(err, np.zeros(len(err)), 100, tags=tags)
    assert list(tab.columns[-2:]) == ["tag_oracle", "tag_oracle_gap_closed"]
    # cross-fitted: a tag set's score is the other half's mean, whatever its own errors
    score = feature_ranking.tag_oracle(np.array([1.0, 9.0, 2.0, 30.0]), np.array([3, 3, 3, 7]))
    assert score[3] == pytest.approx(10.5)  # a lone tag set: the overall mean, not its own
    assert len(set(score[:3].round(9))) <= 2  # one value per half of a tag set
    one_big_group = feature_ranking.ranking_table(err, np.zeros(len(err)), 50,
                                                  tags=np.zeros(len(err), int))
    assert abs(one_big_group["tag_oracle_gap_closed"].iloc[0]) < 0.1  # not reversed
    assert tab["tag_oracle_gap_closed"].iloc[0] > 0.9
    assert abs(tab["gap_closed"].iloc[0]) < 0.1
    noise = feature_ranking.ranking_table(err, np.zeros(len(err)), 100, frames=tags,
                                          chi2=err, tags=rng.integers(0, 256, len(tags)))
    assert abs(noise["tag_oracle_gap_closed"].iloc[0]) < 0.1
    assert noise["frame_oracle_gap_closed"].iloc[0] > 0.9  # the same tags as group keys
    assert list(noise.columns[-6:]) == ["frame_oracle", "frame_oracle_gap_closed",
                                        "label_oracle", "label_oracle_gap_closed",
                                        "tag_oracle", "tag_oracle_gap_closed"]


def _log(index: int, event: str, uv: list[list[float]], ids: list[int], map_id: int = 0
         ) -> object:
    from ipr_exp.perception.vslam.records import FrameLog

    n = len(ids)
    return FrameLog(index, 0.1 * index, event, map_id, np.eye(4), uv=np.array(uv, float),
                    chi2=np.zeros(n), inlier=np.ones(n, bool), n_seen=np.ones(n, int),
                    cost=np.full(n, 0.1 * index), point_ids=np.array(ids))


def test_gt_reprojection_error_is_against_the_map_point() -> None:
    """A camera driving forward 1 m per frame past three points 10 m ahead: a static point
    observed where it projects has error 0; a point that slides 1 px per frame (a moving
    object) accumulates 1, 2, 3 px against its first observation (a frame-to-frame error
    would stay at 1 px); a point first seen without depth is not scored; a new map
    re-anchors its points, and the tag map is read under each later observation."""
    K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
    poses = np.repeat(np.eye(4)[None], 5, axis=0)
    poses[:, 2, 3] = np.arange(5.0)
    X = np.array([[1.0, 0.5, 10.0], [-1.0, 0.0, 10.0], [0.0, -1.0, 10.0]])

    def observe(i: int) -> list[list[float]]:
        pc = X - poses[i, :3, 3]
        return ((pc @ K.T)[:, :2] / pc[:, 2:]).tolist()

    depth = np.full((100, 100), 10.0)
    uv0 = observe(0)
    depth[int(round(uv0[2][1])), int(round(uv0[2][0]))] = np.nan  # point 2: no depth
    logs = [_log(0, "init", uv0, [0, 1, 2])]
    for i in (1, 2, 3):
        uv = observe(i)
        uv[1][0] += i  # point 1 slides along u
        logs.append(_log(i, "tracked", uv, [0, 1, 2]))
    logs.append(_log(4, "tracked", observe(4)[:1], [0], map_id=1))  # a new map: anchor only
    tags = np.zeros((100, 100), np.uint8)
    tags[:, :50] = 4  # the left half (point 1's side) is tagged

    def depth_of(i: int) -> np.ndarray:
        return depth if i == 0 else np.full((100, 100), 10.0 - i)

    fe = gt_reprojection_errors(logs, poses, depth_of, K, lambda i: tags)
    assert fe.frames.tolist() == [1, 1, 2, 2, 3, 3]
    # depth at later frames is not read for anchored points (it would move them)
    assert fe.errors == pytest.approx([0, 1, 0, 2, 0, 3], abs=1e-9)
    assert fe.costs == pytest.approx([0.1, 0.1, 0.2, 0.2, 0.3, 0.3])
    assert fe.tags.tolist() == [0, 4, 0, 4, 0, 4]
    assert len(fe.chi2) == 6
    none = gt_reprojection_errors(logs[:1], poses, depth_of, K)
    assert len(none.errors) == 0 and none.errors.dtype == float
    # the camera drives past point 0 (it ends 0.02 m ahead, then behind): a gross
    # mismatch scores the image diagonal, neither a 5000 px projection nor nothing
    near = poses.copy()
    near[3, 2, 3], near[2, 2, 3] = 9.98, 10.5
    fe = gt_reprojection_errors(logs[:4], near, depth_of, K)
    diagonal = np.hypot(100, 100)
    assert fe.errors.tolist()[2] == pytest.approx(diagonal)  # frame 2: behind the camera
    assert fe.errors.tolist()[4] == pytest.approx(diagonal)  # frame 3: 0.02 m ahead
    assert fe.errors.max() == pytest.approx(diagonal) and len(fe.errors) == 6
