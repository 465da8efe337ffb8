"""Stereo geometry and motion-only BA against closed forms and known poses."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from ipr_exp.contracts.distributions import MIN_HUBER_THRESHOLD, HuberReprojection
from ipr_exp.perception.vslam import backend

FX, FY, CX, CY, B = 400.0, 400.0, 160.0, 120.0, 0.5


def _orb_thresholds(n: int) -> np.ndarray:
    """ORB-SLAM's per-edge Huber thresholds: the cost-map rule at c = 0, i.e. theta_max."""
    return HuberReprojection.from_cost(np.zeros(n), backend.THETA_MAX_STEREO).threshold


def _scene(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-8, 8, n), rng.uniform(-3, 2, n), rng.uniform(5, 30, n)]


def _pose(rx: float, ry: float, t: tuple[float, float, float]) -> np.ndarray:
    return gtsam.Pose3(gtsam.Rot3.Rodrigues(rx, ry, 0.0), gtsam.Point3(*t)).matrix()


def test_triangulation_and_projection_match_closed_forms() -> None:
    pts = _scene(50)
    obs, z = backend.project_stereo(np.eye(4), pts, FX, FY, CX, CY, B)
    assert np.allclose(z, pts[:, 2])
    assert np.allclose(obs[:, 0], FX * pts[:, 0] / pts[:, 2] + CX)
    assert np.allclose(obs[:, 0] - obs[:, 1], FX * B / pts[:, 2])  # disparity = f b / z
    back = backend.triangulate_stereo(obs[:, [0, 2]], obs[:, 1], FX, FY, CX, CY, B)
    assert np.allclose(back, pts)
    # GTSAM's stereo camera agrees, for a non-identity pose too
    T = _pose(0.05, -0.1, (0.3, 0.1, 1.0))
    ours, _ = backend.project_stereo(T, pts, FX, FY, CX, CY, B)
    cam = gtsam.StereoCamera(gtsam.Pose3(T), backend.calibration(FX, FY, CX, CY, B))
    theirs = np.array([[sp.uL(), sp.uR(), sp.v()] for sp in
                       (cam.project(gtsam.Point3(*p)) for p in pts)])
    assert np.allclose(ours, theirs, atol=1e-9)


def test_reprojection_chi2_matches_gtsam_unwhitened_error() -> None:
    pts = _scene(5)
    T = _pose(0.02, 0.03, (0.1, 0.0, 0.4))
    obs, _ = backend.project_stereo(T, pts, FX, FY, CX, CY, B)
    obs = obs + np.array([0.7, -0.4, 0.3])
    K = backend.calibration(FX, FY, CX, CY, B)
    res = backend.motion_only_ba(T, pts, obs, np.ones(5), np.full(5, 1e3), K, rounds=0)
    assert res.rounds == 0
    from gtsam.symbol_shorthand import L, X
    for j in range(5):
        f = gtsam.GenericStereoFactor3D(gtsam.StereoPoint2(*obs[j]),
                                        gtsam.noiseModel.Isotropic.Sigma(3, 2.0), X(0), L(0), K)
        v = gtsam.Values()
        v.insert(X(0), gtsam.Pose3(T))
        v.insert(L(0), gtsam.Point3(*pts[j]))
        e = f.unwhitenedError(v)
        assert np.sum(e ** 2) / 4.0 == pytest.approx(np.sum(0.7**2 + 0.4**2 + 0.3**2) / 4.0)


def test_motion_only_ba_recovers_known_pose_from_noisy_stereo() -> None:
    pts = _scene(150, seed=1)
    T_true = _pose(0.03, -0.05, (0.4, -0.1, 1.2))
    obs, _ = backend.project_stereo(T_true, pts, FX, FY, CX, CY, B)
    obs += np.random.default_rng(2).normal(0, 0.5, obs.shape)
    K = backend.calibration(FX, FY, CX, CY, B)
    T0 = _pose(0.0, 0.0, (0.0, 0.0, 0.8))
    res = backend.motion_only_ba(T0, pts, obs, np.ones(len(pts)),
                                 _orb_thresholds(len(pts)), K)
    assert res.rounds == 4
    assert np.linalg.norm(res.T_wc[:3, 3] - T_true[:3, 3]) < 0.05
    assert res.inliers.mean() > 0.9
    assert np.median(res.chi2) < 3.0


def test_per_feature_huber_threshold_changes_the_solution_with_outliers() -> None:
    """Outliers with a tiny threshold (high cost) barely pull the pose; with theta_max they do.
    Gating is disabled (chi2_gate=inf) and the kernel kept in every round to isolate the
    effect of the per-feature Huber thresholds."""
    pts = _scene(60, seed=3)
    T_true = _pose(0.0, 0.02, (0.2, 0.0, 1.0))
    obs, _ = backend.project_stereo(T_true, pts, FX, FY, CX, CY, B)
    bad = np.arange(20)
    obs[bad] += np.array([12.0, 12.0, -8.0])
    K = backend.calibration(FX, FY, CX, CY, B)
    cost = np.zeros(len(pts))
    cost[bad] = 0.95
    kw = dict(rounds=2, robust_rounds=2, chi2_gate=np.inf)
    plain = backend.motion_only_ba(T_true, pts, obs, np.ones(len(pts)),
                                   _orb_thresholds(len(pts)), K, **kw)
    huber = HuberReprojection.from_cost(cost, backend.THETA_MAX_STEREO).threshold
    intro = backend.motion_only_ba(T_true, pts, obs, np.ones(len(pts)), huber, K, **kw)
    err_plain = np.linalg.norm(plain.T_wc[:3, 3] - T_true[:3, 3])
    err_intro = np.linalg.norm(intro.T_wc[:3, 3] - T_true[:3, 3])
    assert err_intro < 0.5 * err_plain
    th = HuberReprojection.from_cost(np.array([0.0, 0.5, 1.0]),
                                     backend.THETA_MAX_STEREO).threshold
    assert th[0] == pytest.approx(np.sqrt(7.815))
    assert th[1] == pytest.approx(np.sqrt(7.815) / 3)
    assert th[2] == pytest.approx(MIN_HUBER_THRESHOLD)


def test_motion_only_ba_with_no_features_is_a_no_op() -> None:
    K = backend.calibration(FX, FY, CX, CY, B)
    res = backend.motion_only_ba(np.eye(4), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0),
                                 np.zeros(0), K)
    assert res.rounds == 0 and len(res.inliers) == 0


def test_motion_only_ba_rounds_follow_the_original() -> None:
    """ORB-SLAM2's PoseOptimization (REFERENCE.md 3): the robust kernel in rounds 1-3 only,
    every round restarting from the initial pose, and an edge gated out in one round
    re-activated once the pose brings it back under the gate."""
    pts = _scene(40, seed=5)
    T_true = _pose(0.0, 0.02, (0.2, 0.0, 1.0))
    K = backend.calibration(FX, FY, CX, CY, B)
    clean, _ = backend.project_stereo(T_true, pts, FX, FY, CX, CY, B)
    # restart: with one LM iteration per round and no gate, rounds 1-3 (same kernel, same
    # edges, same start) reach the same pose; carrying the pose over would keep converging
    T0 = _pose(0.05, -0.05, (0.8, 0.3, 0.2))
    res = backend.motion_only_ba(T0, pts, clean, np.ones(len(pts)),
                                 _orb_thresholds(len(pts)), K, iterations=1,
                                 chi2_gate=np.inf)
    assert [robust for robust, _, _ in res.trace] == [True, True, True, False]
    poses = [T for _, T, _ in res.trace]
    assert np.allclose(poses[0], poses[1]) and np.allclose(poses[1], poses[2])
    assert not np.allclose(poses[2], poses[3], atol=1e-4)  # round 4: no kernel
    # re-activation: outliers bias round 1 enough to gate an inlier on the far side
    obs = clean.copy()
    obs[:12] += np.array([4.0, 4.0, 0.0])
    obs[12] += np.array([-1.7, -1.7, 0.0])  # chi2 5.8 at the true pose, under 7.815
    res = backend.motion_only_ba(T_true, pts, obs, np.ones(len(pts)),
                                 _orb_thresholds(len(pts)), K)
    active_12 = [act[12] for _, _, act in res.trace]
    assert active_12[0] is np.False_ and active_12[-1] is np.True_
    assert res.inliers[12] and res.chi2[12] < backend.CHI2_STEREO
    assert np.linalg.norm(res.T_wc[:3, 3] - T_true[:3, 3]) < 0.02


def test_local_ba_drops_the_kernel_and_gated_edges_in_its_second_pass(monkeypatch) -> None:
    """Local BA: robust first pass, then only edges under the gate, without the kernel."""
    seen: list[tuple[int, bool]] = []
    real = gtsam.GenericStereoFactor3D

    def spy(meas, model, *rest):  # every stereo edge local BA builds, in order
        seen.append((len(seen), isinstance(model, gtsam.noiseModel.Robust)))
        return real(meas, model, *rest)

    monkeypatch.setattr(backend.gtsam, "GenericStereoFactor3D", spy)
    pts = _scene(30, seed=7)
    poses = {0: np.eye(4), 1: _pose(0.0, 0.01, (0.1, 0.0, 0.8))}
    kf, pid, obs = [], [], []
    for k, T in poses.items():
        o, _ = backend.project_stereo(T, pts, FX, FY, CX, CY, B)
        kf += [k] * len(pts)
        pid += list(range(len(pts)))
        obs.append(o)
    obs = np.concatenate(obs)
    obs[len(pts) + 3] += np.array([15.0, 15.0, 0.0])  # one gross outlier in keyframe 1
    huber = np.full(len(obs), backend.THETA_MAX_STEREO)
    huber[10:15] = MIN_HUBER_THRESHOLD  # cost 1: the kernel is built at the floor, not at 0
    problem = backend.LocalBAProblem(
        kf_poses=poses, fixed_kfs={0}, points={i: p for i, p in enumerate(pts)},
        kf_ids=np.array(kf), point_ids=np.array(pid), obs=obs,
        sigmas=np.ones(len(obs)), huber=huber)
    _, _, outlier = backend.local_ba(problem, backend.calibration(FX, FY, CX, CY, B))
    first = [robust for _, robust in seen[:len(obs)]]
    second = [robust for _, robust in seen[len(obs):]]
    assert all(first) and len(first) == len(obs)
    # gated edges (the outlier, perhaps its partner in keyframe 0) are left out
    assert not any(second) and len(obs) - 3 <= len(second) < len(obs)
    assert outlier[len(pts) + 3] and outlier.sum() <= 2


def test_vectorised_pose_jacobian_matches_finite_differences_of_gtsam_retraction() -> None:
    from ipr_exp.perception.vslam.pose_solver import StereoPoseProblem

    pts = _scene(30, seed=7)
    T = _pose(0.1, -0.2, (0.5, -0.2, 0.7))
    obs, _ = backend.project_stereo(T, pts, FX, FY, CX, CY, B)
    prob = StereoPoseProblem(pts, obs + 1.0, np.full(30, 1.5), (FX, FY, CX, CY, B))
    r0, J = prob.residuals(T, jacobian=True)
    num = np.zeros_like(J)
    for k in range(6):
        step = np.zeros(6)
        step[k] = 1e-7
        r1, _ = prob.residuals(gtsam.Pose3(T).retract(step).matrix())
        num[:, :, k] = (r1 - r0) / 1e-7
    assert np.allclose(J, num, rtol=1e-4, atol=1e-3 * np.abs(J).max())


@pytest.mark.parametrize("robust_rounds", [3, 0])
def test_vectorised_motion_only_ba_reaches_the_gtsam_solution(robust_rounds: int) -> None:
    """The tracker's default solver minimises GTSAM's error: same pose, gates and chi2 in
    every round, with outliers, per-edge Huber thresholds and a point behind the camera."""
    pts = _scene(200, seed=8)
    T_true = _pose(0.02, 0.04, (0.3, -0.1, 0.9))
    obs, _ = backend.project_stereo(T_true, pts, FX, FY, CX, CY, B)
    rng = np.random.default_rng(9)
    obs += rng.normal(0, 0.8, obs.shape)
    obs[:25] += rng.normal(0, 15.0, (25, 3))
    pts[30] = T_true[:3, :3] @ np.array([0.0, 0.0, -5.0]) + T_true[:3, 3]  # behind
    cost = rng.uniform(0, 1, 200)
    cost[40:60] = 1.0  # the smallest threshold (1e-3): its kernel must still be built
    huber = HuberReprojection.from_cost(cost, backend.THETA_MAX_STEREO).threshold
    K = backend.calibration(FX, FY, CX, CY, B)
    T0 = _pose(0.0, 0.0, (0.1, 0.0, 0.5))
    a, b = (backend.motion_only_ba(T0, pts, obs, np.full(200, 1.2), huber, K,
                                   robust_rounds=robust_rounds, solver=s)
            for s in ("vectorised", "gtsam"))
    assert a.rounds == b.rounds == 4
    assert np.allclose(a.T_wc, b.T_wc, atol=1e-5)
    assert np.array_equal(a.inliers, b.inliers) and not a.inliers[30]
    # rounds stop at LM's relative tolerance, so intermediate poses agree to ~0.1 mm
    for (ra, Ta, act_a), (rb, Tb, act_b) in zip(a.trace, b.trace, strict=True):
        assert ra == rb and np.allclose(Ta, Tb, atol=1e-4) and np.array_equal(act_a, act_b)
    assert np.linalg.norm(a.T_wc[:3, 3] - T_true[:3, 3]) < 0.05


def test_unknown_motion_only_solver_is_named() -> None:
    from ipr_exp.perception.vslam import SlamSettings

    with pytest.raises(ValueError, match="motion_only_solver: 'g2o'"):
        SlamSettings(motion_only_solver="g2o")
    with pytest.raises(ValueError, match="'g2o' is not one of"):
        backend.motion_only_ba(np.eye(4), np.zeros((3, 3)), np.zeros((3, 3)), np.ones(3),
                               np.ones(3), backend.calibration(FX, FY, CX, CY, B), solver="g2o")


def test_information_scaling_removes_a_consistent_bias_the_huber_rule_keeps() -> None:
    """Features off by a consistent 1.5 px (inside the gate: a reflection's wrong depth that
    the pose can partly explain) bias the pose under ORB-SLAM's loss. A cost of 1 through
    IV-SLAM's Huber rule alone leaves the bias exactly: the last round runs without the
    kernel (ORB-SLAM2's PoseOptimization), so thresholds act only through which edges the
    gate drops, and these pass it. The information scaling removes the bias."""
    from ipr_exp.perception.vslam.costs import information_weight

    pts = _scene(200, seed=11)
    T_true = _pose(0.0, 0.0, (0.0, 0.0, 0.0))
    obs, _ = backend.project_stereo(T_true, pts, FX, FY, CX, CY, B)
    obs = obs + np.random.default_rng(12).normal(0, 0.1, obs.shape)
    bad = np.arange(60)
    obs[bad, :2] += 1.5  # a horizontal shift of both columns: a consistent lateral bias
    cost = np.zeros(200)
    cost[bad] = 1.0
    K = backend.calibration(FX, FY, CX, CY, B)
    huber = HuberReprojection.from_cost(cost, backend.THETA_MAX_STEREO).threshold

    def err(**kw: object) -> float:
        res = backend.motion_only_ba(T_true, pts, obs, np.ones(200), **kw, K=K)
        assert res.inliers[bad].mean() > 0.9  # inside the gate: gating does not help
        return float(np.linalg.norm(res.T_wc[:3, 3] - T_true[:3, 3]))

    plain = err(huber=_orb_thresholds(200))
    huber_only = err(huber=huber)
    scaled = err(huber=huber, info=information_weight(cost))
    assert huber_only == pytest.approx(plain, rel=1e-6)
    assert scaled < 0.2 * plain
    assert information_weight(np.array([0.0, 0.5, 1.0])) == pytest.approx([1.0, 0.25, 1e-3])
