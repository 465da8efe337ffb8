"""How a cost map reaches the SLAM's features: the cost under each keypoint, the edge
oracle's interface, and the information scaling a cost may add (IV-SLAM's consumer)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

#: a cost-map function: left image -> per-pixel cost in [0, 1]. An object with a
#: ``frame_cost(index, left)`` method is asked through it instead (a cost that depends on the
#: frame, not only on its image: the oracle cost map of ``introspection.oracle_cost``)
CostFn = Callable[[np.ndarray], np.ndarray]


class EdgeOracle(Protocol):
    """Costs that depend on the matched map point, not only on the pixel: asked for every
    pose optimisation's edges (``introspection.pose_oracle``)."""

    def edge_costs(self, index: int, last_index: int, T_last: np.ndarray,
                   points_w: np.ndarray, obs: np.ndarray, sigmas: np.ndarray,
                   intr: tuple[float, float, float, float, float]) -> np.ndarray: ...


def nearest_pixels(uv: np.ndarray, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) integer columns and rows of each keypoint's nearest pixel inside ``shape``."""
    h, w = shape[:2]
    return (np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1),
            np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1))


#: the smallest information weight a cost gives (c = 1: sigma x ~32)
INFO_FLOOR = 1e-3


def information_weight(cost: np.ndarray) -> np.ndarray:
    """(1 - c)^2 for costs c in [0, 1], floored at :data:`INFO_FLOOR`: a feature predicted to
    be off by much counts as a far noisier measurement, not only as a heavier-tailed one."""
    c = np.clip(np.asarray(cost, np.float64), 0.0, 1.0)
    return np.maximum((1.0 - c) ** 2, INFO_FLOOR)


def costs_at(costmap: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The cost c in [0, 1] of each feature: the cost map at its nearest pixel, so the
    tracker and the feature ranking read a feature's cost the same way."""
    u, v = nearest_pixels(uv, costmap.shape)
    return np.clip(costmap[v, u].astype(float), 0.0, 1.0)
