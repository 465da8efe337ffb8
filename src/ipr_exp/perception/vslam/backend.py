"""Back end: motion-only and local bundle adjustment with stereo factors (GTSAM; the
motion-only rounds by default as 6-unknown normal equations in numpy, ``pose_solver``).

Each edge carries its own Huber threshold, given by the caller (the tracker takes it from
the introspection function's error distribution,
:class:`~ipr_exp.contracts.distributions.HuberReprojection`: theta_max for ORB-SLAM,
theta_max (1 - c) / (1 + c) for IV-SLAM). Outlier gates stay at the unscaled 95% chi-square
quantile (REFERENCE.md section 3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import L, X

#: 95% chi-square quantile, 3 dof (stereo edge) and its square root (ORB-SLAM's Huber delta)
CHI2_STEREO = 7.815
THETA_MAX_STEREO = float(np.sqrt(CHI2_STEREO))
#: sigma of the priors that pin map points (motion-only BA) and fixed keyframes (local BA)
PIN_SIGMA = 1e-6
#: Levenberg-Marquardt stops early once an iteration improves the error less than this
LM_RELATIVE_TOL = 1e-4
LM_ABSOLUTE_TOL = 1e-6
#: noise models are shared between edges whose Huber thresholds agree to this many decimals
#: (0.01: negligible for the loss); the cache is cleared past NOISE_CACHE_SIZE models
HUBER_DECIMALS = 2
NOISE_CACHE_SIZE = 20000


def to_pose3(T: np.ndarray) -> gtsam.Pose3:
    return gtsam.Pose3(np.asarray(T, np.float64))


def calibration(fx: float, fy: float, cx: float, cy: float, baseline: float) -> gtsam.Cal3_S2Stereo:
    return gtsam.Cal3_S2Stereo(fx, fy, 0.0, cx, cy, baseline)


def project_stereo(T_wc: np.ndarray, points_w: np.ndarray, fx: float, fy: float, cx: float,
                   cy: float, baseline: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form stereo projection (uL, uR, v) of world points, and their camera depth."""
    R, t = T_wc[:3, :3], T_wc[:3, 3]
    pc = (np.asarray(points_w) - t) @ R
    z = pc[:, 2]
    zs = np.where(np.abs(z) < 1e-9, 1e-9, z)
    ul = fx * pc[:, 0] / zs + cx
    ur = fx * (pc[:, 0] - baseline) / zs + cx
    v = fy * pc[:, 1] / zs + cy
    return np.stack([ul, ur, v], axis=1), z


def triangulate_stereo(uv: np.ndarray, u_right: np.ndarray, fx: float, fy: float, cx: float,
                       cy: float, baseline: float) -> np.ndarray:
    """Closed-form stereo triangulation in the left camera frame: z = fx b / (uL - uR)."""
    disp = uv[:, 0] - u_right
    z = fx * baseline / disp
    x = (uv[:, 0] - cx) * z / fx
    y = (uv[:, 1] - cy) * z / fy
    return np.stack([x, y, z], axis=1)


_NOISE_CACHE: dict[tuple[float, float], gtsam.noiseModel.Base] = {}


#: the smallest Huber threshold an edge gets once quantised (distributions.MIN_HUBER_THRESHOLD)
MIN_DELTA = 1e-3


def quantise_delta(delta: np.ndarray | float) -> np.ndarray:
    """Huber thresholds to HUBER_DECIMALS decimals, never under MIN_DELTA (the threshold an
    edge's kernel is built with, in both motion-only solvers and local BA)."""
    return np.maximum(np.round(np.asarray(delta, float), HUBER_DECIMALS), MIN_DELTA)


def _noise(sigma: float, delta: float | None) -> gtsam.noiseModel.Base:
    """Isotropic (or Huber-robust) stereo noise; models shared through a small cache."""
    key = (round(float(sigma), 6), -1.0 if delta is None else float(quantise_delta(delta)))
    model = _NOISE_CACHE.get(key)
    if model is None:
        if len(_NOISE_CACHE) > NOISE_CACHE_SIZE:
            _NOISE_CACHE.clear()
        model = _NOISE_CACHE[key] = _make_noise(key[0], None if delta is None else key[1])
    return model


def _noise_models(sigmas: np.ndarray, deltas: np.ndarray | None) -> list[gtsam.noiseModel.Base]:
    """:func:`_noise` of every edge, looked up once per distinct (sigma, delta)."""
    sig = np.round(np.asarray(sigmas, float), 6)
    dl = np.full(len(sig), -1.0) if deltas is None else quantise_delta(deltas)
    pairs, inverse = np.unique(np.stack([sig, dl], axis=1), axis=0, return_inverse=True)
    made = [_noise(s, None if d < 0 else d) for s, d in pairs.tolist()]
    return [made[i] for i in inverse.ravel().tolist()]


def _make_noise(sigma: float, delta: float | None) -> gtsam.noiseModel.Base:
    base = gtsam.noiseModel.Isotropic.Sigma(3, float(sigma))
    if delta is None:
        return base
    return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(float(delta)),
                                          base)


def _lm_params(iterations: int) -> gtsam.LevenbergMarquardtParams:
    p = gtsam.LevenbergMarquardtParams()
    p.setMaxIterations(int(iterations))
    p.setLinearSolverType("SEQUENTIAL_CHOLESKY")
    p.setRelativeErrorTol(LM_RELATIVE_TOL)
    p.setAbsoluteErrorTol(LM_ABSOLUTE_TOL)
    return p


@dataclass
class MotionOnlyResult:
    """Optimised pose, inlier mask and each edge's chi-square at the final round."""

    T_wc: np.ndarray
    inliers: np.ndarray
    chi2: np.ndarray
    rounds: int
    fidx: np.ndarray | None = None  # the tracker's feature index of each edge
    pids: np.ndarray | None = None  # and its map point id
    #: per round: whether the kernel was robust, the pose it reached, the active edges after
    trace: list[tuple[bool, np.ndarray, np.ndarray]] = field(default_factory=list)


#: how motion-only BA solves each round: "vectorised" (pose_solver: the 6 pose unknowns'
#: normal equations, vectorised) or "gtsam" (map points pinned as variables; the reference)
MOTION_ONLY_SOLVERS = ("vectorised", "gtsam")


def motion_only_ba(T_init: np.ndarray, points_w: np.ndarray, obs: np.ndarray,
                   sigmas: np.ndarray, huber: np.ndarray, K: gtsam.Cal3_S2Stereo,
                   rounds: int = 4, iterations: int = 10, robust_rounds: int = 3,
                   chi2_gate: float = CHI2_STEREO, solver: str = "vectorised",
                   info: np.ndarray | None = None) -> MotionOnlyResult:
    """ORB-SLAM2's PoseOptimization: map points fixed, the camera pose optimised.

    ``rounds`` rounds of ``iterations`` LM iterations, every round restarting from
    ``T_init`` (as the original resets the vertex to the frame's initial pose); after each
    round edges whose chi2 (from the *unwhitened* error over sigma^2, so the robust loss does
    not hide it) exceeds ``chi2_gate`` are deactivated, and re-activated if they fall back
    under it; the robust kernel is used in the first ``robust_rounds`` rounds only (the
    original drops it after ``it == 2``: rounds 1-3 robust, round 4 not; REFERENCE 3).
    ``solver`` picks how a round is solved (``MOTION_ONLY_SOLVERS``); both minimise the
    same error. ``info`` scales each edge's information (its noise sigma by 1/sqrt(info));
    the gate keeps the unscaled ``sigmas``.
    """
    if solver not in MOTION_ONLY_SOLVERS:
        raise ValueError(f"motion-only BA solver '{solver}' is not one of "
                         f"{', '.join(MOTION_ONLY_SOLVERS)}")
    n = len(obs)
    if n == 0:
        return MotionOnlyResult(np.asarray(T_init, float), np.zeros(0, bool), np.zeros(0), 0)
    sigmas = np.asarray(sigmas, float)
    points_w = np.asarray(points_w, float)
    obs = np.asarray(obs, float)
    noise = sigmas if info is None else sigmas / np.sqrt(np.asarray(info, float))
    solve = (_vectorised_rounds if solver == "vectorised" else _gtsam_rounds)(
        T_init, points_w, obs, noise, huber, K, iterations)
    active = np.ones(n, bool)
    pose = np.asarray(T_init, float)
    chi2 = np.zeros(n)
    done = 0
    trace: list[tuple[bool, np.ndarray, np.ndarray]] = []
    for r in range(rounds):
        robust = r < robust_rounds
        idx = np.flatnonzero(active)
        if len(idx) < 3:
            break
        found = solve(idx, robust)
        if found is None:
            break
        pose = found
        done = r + 1
        pred, z = project_stereo(pose, points_w, K.fx(), K.fy(), K.px(), K.py(),
                                 K.baseline())
        err = pred - obs
        chi2 = np.sum(err * err, axis=1) / sigmas ** 2
        chi2[z <= 0] = np.inf
        active = chi2 <= chi2_gate
        trace.append((robust, pose.copy(), active.copy()))
    return MotionOnlyResult(pose, active, chi2, done, trace=trace)


RoundSolver = Callable[[np.ndarray, bool], "np.ndarray | None"]


def _vectorised_rounds(T_init: np.ndarray, points_w: np.ndarray, obs: np.ndarray,
                        sigmas: np.ndarray, huber: np.ndarray, K: gtsam.Cal3_S2Stereo,
                        iterations: int) -> RoundSolver:
    from ipr_exp.perception.vslam.pose_solver import StereoPoseProblem, optimise_pose

    problem = StereoPoseProblem(points_w, obs, sigmas,
                                (K.fx(), K.fy(), K.px(), K.py(), K.baseline()))
    # thresholds as the GTSAM path's shared noise models quantise them
    delta = quantise_delta(huber)

    def solve(idx: np.ndarray, robust: bool) -> np.ndarray | None:
        return optimise_pose(problem, T_init, idx, delta if robust else None, iterations,
                             LM_RELATIVE_TOL, LM_ABSOLUTE_TOL)
    return solve


def _gtsam_rounds(T_init: np.ndarray, points_w: np.ndarray, obs: np.ndarray,
                  sigmas: np.ndarray, huber: np.ndarray, K: gtsam.Cal3_S2Stereo,
                  iterations: int) -> RoundSolver:
    # Built once per call: every round starts from the same values, and only the set of
    # active stereo factors (and their kernel) changes. Points are variables pinned by
    # tight priors, which keeps every variable in the graph when its edge is inactive.
    start = to_pose3(T_init)
    values = gtsam.Values()
    values.insert(X(0), start)
    priors = gtsam.NonlinearFactorGraph()
    tight = gtsam.noiseModel.Isotropic.Sigma(3, PIN_SIGMA)
    for j, p in enumerate(points_w):
        pt = gtsam.Point3(*p)
        values.insert(L(j), pt)
        priors.add(gtsam.PriorFactorPoint3(L(j), pt, tight))
    meas = [gtsam.StereoPoint2(*o) for o in obs]
    factors: dict[tuple[bool, int], gtsam.GenericStereoFactor3D] = {}

    def factor(j: int, robust: bool) -> gtsam.GenericStereoFactor3D:
        f = factors.get((robust, j))
        if f is None:
            f = factors[(robust, j)] = gtsam.GenericStereoFactor3D(
                meas[j], _noise(sigmas[j], huber[j] if robust else None), X(0), L(j), K)
        return f

    def solve(idx: np.ndarray, robust: bool) -> np.ndarray | None:
        graph = gtsam.NonlinearFactorGraph(priors)
        for j in idx:
            graph.add(factor(int(j), robust))
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, values,
                                                       _lm_params(iterations)).optimize()
        except RuntimeError:
            return None
        return result.atPose3(X(0)).matrix()
    return solve


@dataclass
class LocalBAProblem:
    """Edges of a local BA window: edge e observes point ``point_ids[e]`` from keyframe
    ``kf_ids[e]`` with measurement ``obs[e]``, sigma ``sigmas[e]`` and Huber ``huber[e]``."""

    kf_poses: dict[int, np.ndarray]
    fixed_kfs: set[int]
    points: dict[int, np.ndarray]
    kf_ids: np.ndarray
    point_ids: np.ndarray
    obs: np.ndarray
    sigmas: np.ndarray
    huber: np.ndarray
    info: np.ndarray | None = None  # information weights: the factor's sigma / sqrt(info)


def local_ba(problem: LocalBAProblem, K: gtsam.Cal3_S2Stereo,
             iterations: tuple[int, int] = (5, 10),
             chi2_gate: float = CHI2_STEREO) -> tuple[dict[int, np.ndarray],
                                                      dict[int, np.ndarray], np.ndarray]:
    """ORB-SLAM2's LocalBundleAdjustment: ``iterations[0]`` robust iterations (per-edge
    Huber), then edges over the gate are left out and ``iterations[1]`` more run without
    the robust kernel; the final outlier mask is checked over every edge.

    Returns optimised keyframe poses, point positions and the per-edge outlier mask.
    """
    n = len(problem.obs)
    outlier = np.zeros(n, bool)
    poses = {k: to_pose3(T) for k, T in problem.kf_poses.items()}
    points = {p: np.asarray(x, float) for p, x in problem.points.items()}
    if n == 0:
        return problem.kf_poses, problem.points, outlier
    meas = [gtsam.StereoPoint2(*o) for o in problem.obs]
    noise = (problem.sigmas if problem.info is None
             else problem.sigmas / np.sqrt(np.asarray(problem.info, float)))
    # per-edge keys and noise models made once for both passes (the per-edge Python work
    # is most of local BA's time outside GTSAM's own optimize)
    kf_list, pt_list = problem.kf_ids.astype(int).tolist(), problem.point_ids.astype(int).tolist()
    x_key = {k: X(k) for k in set(kf_list)}
    l_key = {p: L(p) for p in set(pt_list)}
    models = {True: _noise_models(noise, problem.huber), False: _noise_models(noise, None)}
    tight = gtsam.noiseModel.Isotropic.Sigma(6, PIN_SIGMA)
    for pass_no, it in enumerate(iterations):
        robust = pass_no == 0
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        used_k: set[int] = set()
        used_p: set[int] = set()
        pass_models = models[robust]
        for e in np.flatnonzero(~outlier).tolist():
            k, p = kf_list[e], pt_list[e]
            graph.add(gtsam.GenericStereoFactor3D(meas[e], pass_models[e], x_key[k],
                                                  l_key[p], K))
            used_k.add(k)
            used_p.add(p)
        for k in used_k:
            values.insert(X(k), poses[k])
            if k in problem.fixed_kfs:
                graph.add(gtsam.PriorFactorPose3(X(k), poses[k], tight))
        if not used_k & problem.fixed_kfs:  # gauge: fix the oldest keyframe
            k0 = min(used_k)
            graph.add(gtsam.PriorFactorPose3(X(k0), poses[k0], tight))
        for p in used_p:
            values.insert(l_key[p], points[p])
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, values, _lm_params(it)).optimize()
        except RuntimeError:
            break
        for k in used_k:
            if k not in problem.fixed_kfs:
                poses[k] = result.atPose3(X(k))
        for p in used_p:
            points[p] = result.atPoint3(l_key[p])
        # outlier check over every edge with the current estimate
        uniq, inverse = np.unique(problem.point_ids, return_inverse=True)
        P = np.stack([points[p] for p in uniq.tolist()])[inverse.ravel()]
        chi2 = np.empty(n)
        for k in np.unique(problem.kf_ids):
            sel = problem.kf_ids == k
            pred, z = project_stereo(poses[int(k)].matrix(), P[sel], K.fx(), K.fy(), K.px(),
                                     K.py(), K.baseline())
            e2 = np.sum((pred - problem.obs[sel]) ** 2, axis=1) / problem.sigmas[sel] ** 2
            e2[z <= 0] = np.inf
            chi2[sel] = e2
        outlier = chi2 > chi2_gate
    return ({k: poses[k].matrix() for k in poses}, points, outlier)
