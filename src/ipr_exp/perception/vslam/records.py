"""What the SLAM leaves behind: one log per frame (the labeler's raw material and the
evaluation's input) and the sub-trajectories of its maps."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FrameLog:
    """What SLAM did on one frame: the labeler's raw material and the evaluation's input.

    ``uv``, ``chi2``, ``n_seen``, ``cost`` and ``point_ids`` describe the features of the
    final motion-only BA round (``inlier`` after its last gate).
    """

    index: int
    timestamp: float
    event: str  # "init", "tracked", "lost", "skipped"
    map_id: int
    T_wc: np.ndarray | None
    keyframe: bool = False
    uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    chi2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    inlier: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    n_seen: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    point_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    n_features: int = 0


@dataclass
class SubTrajectory:
    """Frames tracked by one map; saved for evaluation when the map grew enough keyframes."""

    map_id: int
    frames: list[int]
    poses: list[np.ndarray]
    n_keyframes: int
