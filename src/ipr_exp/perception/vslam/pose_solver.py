"""Levenberg-Marquardt for one camera pose against fixed map points (stereo edges).

Motion-only BA is a 6-unknown problem with a few hundred edges, solved twice or more per
frame. GTSAM's Python wrapper has no unary stereo-pose factor, so the GTSAM form
(``backend.motion_only_ba(..., solver="gtsam")``) pins every map point as a variable with a
tight prior: each iteration linearises 2N factors and factors a (6 + 3N)-unknown system, which took
~200 ms per call at 500 edges and was most of the tracker's time. This module solves the
same problem (same edge error, per-edge Huber kernel with GTSAM's block reweighting, same
Pose3 retraction, same LM schedule and stopping rule) as vectorised normal equations of
the 6 pose unknowns; ``tests/ivslam/test_vslam_geometry.py`` checks it reaches the GTSAM
solution. Local BA, where points move, stays in GTSAM.
"""

from __future__ import annotations

import gtsam
import numpy as np

#: GTSAM LevenbergMarquardtParams defaults (lambdaInitial, lambdaFactor, lambdaUpperBound)
LAMBDA_INITIAL = 1e-5
LAMBDA_FACTOR = 10.0
LAMBDA_UPPER = 1e5


class StereoPoseProblem:
    """Edges j: map point ``points_w[j]`` observed at (uL, uR, v) ``obs[j]`` with isotropic
    sigma ``sigmas[j]``; ``intr`` = (fx, fy, cx, cy, baseline)."""

    def __init__(self, points_w: np.ndarray, obs: np.ndarray, sigmas: np.ndarray,
                 intr: tuple[float, float, float, float, float]) -> None:
        self.pw = np.asarray(points_w, np.float64)
        self.obs = np.asarray(obs, np.float64)
        self.inv_sigma = 1.0 / np.asarray(sigmas, np.float64)
        self.fx, self.fy, self.cx, self.cy, self.b = (float(v) for v in intr)

    def subset(self, idx: np.ndarray) -> StereoPoseProblem:
        out = StereoPoseProblem.__new__(StereoPoseProblem)
        out.__dict__.update(self.__dict__)
        out.pw, out.obs, out.inv_sigma = self.pw[idx], self.obs[idx], self.inv_sigma[idx]
        return out

    def residuals(self, T_wc: np.ndarray,
                  jacobian: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """Whitened errors (n, 3) and, if asked, their Jacobians (n, 3, 6) in GTSAM's Pose3
        tangent order (rotation, translation). An edge behind the camera has GTSAM's
        constant error 2 fx and a zero Jacobian (GenericStereoFactor)."""
        R, t = T_wc[:3, :3], T_wc[:3, 3]
        pc = (self.pw - t) @ R
        x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
        front = z > 0
        zs = np.where(front, z, 1.0)
        pred = np.empty((len(pc), 3))
        pred[:, 0] = self.fx * x / zs + self.cx
        pred[:, 1] = pred[:, 0] - self.fx * self.b / zs
        pred[:, 2] = self.fy * y / zs + self.cy
        err = np.where(front[:, None], pred - self.obs, 2.0 * self.fx)
        w = self.inv_sigma[:, None]
        r = err * w
        if not jacobian:
            return r, None
        # d(uL, uR, v)/d p_c times d p_c/d xi for T' = T Exp(xi) ([p_c]x for the rotation,
        # -I for the translation), multiplied out per row
        iz = 1.0 / zs
        a, c, d = x * iz, (x - self.b) * iz, y * iz
        fl = self.fx * iz * w[:, 0]
        fv = self.fy * iz * w[:, 0]
        J = np.zeros((len(pc), 3, 6))
        J[:, 0, 0], J[:, 0, 1], J[:, 0, 2] = fl * a * y, -fl * (z + a * x), fl * y
        J[:, 1, 0], J[:, 1, 1], J[:, 1, 2] = fl * c * y, -fl * (z + c * x), fl * y
        J[:, 2, 0], J[:, 2, 1], J[:, 2, 2] = fv * (z + d * y), -fv * d * x, -fv * x
        J[:, 0, 3] = J[:, 1, 3] = -fl
        J[:, 2, 4] = -fv
        J[:, 0, 5], J[:, 1, 5], J[:, 2, 5] = fl * a, fl * c, fv * d
        J[~front] = 0.0
        return r, J


def _huber(norm: np.ndarray, delta: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Per-edge loss and IRLS weight of the whitened error norm (GTSAM's Huber, block
    reweighting; plain least squares when ``delta`` is None)."""
    if delta is None:
        return 0.5 * norm ** 2, np.ones_like(norm)
    inside = norm <= delta
    loss = np.where(inside, 0.5 * norm ** 2, delta * norm - 0.5 * delta ** 2)
    weight = np.where(inside, 1.0, delta / np.maximum(norm, 1e-12))
    return loss, weight


def optimise_pose(problem: StereoPoseProblem, T_init: np.ndarray, idx: np.ndarray,
                  delta: np.ndarray | None, iterations: int, relative_tol: float,
                  absolute_tol: float) -> np.ndarray:
    """LM over the edges ``idx`` from ``T_init`` (GTSAM's schedule: lambda from 1e-5, x10
    on a rejected step, /10 on an accepted one, stop above 1e5, after ``iterations`` or once
    the error falls by less than the tolerances)."""
    d = None if delta is None else np.asarray(delta, np.float64)[idx]
    problem = problem.subset(idx)
    pose = gtsam.Pose3(np.asarray(T_init, np.float64))

    def error(T: np.ndarray) -> float:
        r, _ = problem.residuals(T)
        return float(_huber(np.linalg.norm(r, axis=1), d)[0].sum())

    T = pose.matrix()
    current = error(T)
    lam = LAMBDA_INITIAL
    for _ in range(int(iterations)):
        r, J = problem.residuals(T, jacobian=True)
        _, wt = _huber(np.linalg.norm(r, axis=1), d)
        J2 = J.reshape(-1, 6)
        Jw = (J * wt[:, None, None]).reshape(-1, 6)
        H = Jw.T @ J2
        g = Jw.T @ r.reshape(-1)
        accepted = False
        while lam <= LAMBDA_UPPER:
            try:
                step = np.linalg.solve(H + lam * np.eye(6), -g)
            except np.linalg.LinAlgError:
                lam *= LAMBDA_FACTOR
                continue
            cand = pose.retract(step)
            new = error(cand.matrix())
            if new <= current:
                accepted = True
                lam /= LAMBDA_FACTOR
                break
            lam *= LAMBDA_FACTOR
        if not accepted:
            break
        decrease = current - new
        pose, T, previous, current = cand, cand.matrix(), current, new
        if decrease < absolute_tol or decrease < relative_tol * previous:
            break
    return T
