"""The pose oracle: each stereo edge's cost from its residual at the *true* camera motion.

The map-point oracle (``oracle_cost``) scores a feature by its track against the point's
true 3D position at the nearest pixel's true depth: it cannot see a map point whose stereo
depth is wrong but tracks consistently, and it blames good corners whose anchor pixel read
the background's depth (docs/IVSLAM.md). This oracle asks the question the tracker's pose
optimisation asks, with the answer known: had the camera moved exactly as the reference says
since the last tracked frame, how far would this edge's map point project from where the
feature was seen? The candidate pose is the last tracked pose composed with the reference's
relative motion, so the map's own drift does not count against a feature, while a point that
moves (a vehicle, a shadow), a wrong stereo depth, or a wrong match does. The edge's chi2 at
that pose is normalised as the training labels are (``labelers.spatiotemporal``:
clamp((chi2 - q50) / (q99 - q50), 0, 1), 3 dof): the cost a perfect labeler would give the
edge of this very frame. It needs reference poses only (no depth), so it also runs on real
drives with ground-truth poses. No predictor knows it: it bounds what any per-feature cost
can buy the tracker through a given consumer.
"""

from __future__ import annotations

import numpy as np

from ipr_exp.labelers.spatiotemporal import normalised_chi2
from ipr_exp.perception.vslam.pose_solver import StereoPoseProblem


class PoseOracle:
    """``edge_costs`` for ``StereoSlam(..., edge_oracle=PoseOracle(seq.poses))``."""

    def __init__(self, poses: np.ndarray) -> None:
        self.poses = np.asarray(poses, np.float64)
        if self.poses.ndim != 3 or self.poses.shape[1:] != (4, 4):
            raise ValueError(f"pose oracle: reference poses must be (N, 4, 4), got "
                             f"{self.poses.shape}")

    def true_motion_pose(self, index: int, last_index: int, T_last: np.ndarray) -> np.ndarray:
        """The current frame's pose had it moved as the reference did since ``last_index``."""
        rel = np.linalg.inv(self.poses[last_index]) @ self.poses[index]
        return np.asarray(T_last, np.float64) @ rel

    def edge_costs(self, index: int, last_index: int, T_last: np.ndarray,
                   points_w: np.ndarray, obs: np.ndarray, sigmas: np.ndarray,
                   intr: tuple[float, float, float, float, float]) -> np.ndarray:
        """Cost in [0, 1] of each edge (map point ``points_w[j]`` seen at ``obs[j]``)."""
        if len(points_w) == 0:
            return np.zeros(0)
        T = self.true_motion_pose(index, last_index, T_last)
        r, _ = StereoPoseProblem(points_w, obs, sigmas, intr).residuals(T)
        return normalised_chi2(np.sum(r * r, axis=1))
