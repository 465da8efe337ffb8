"""What one SLAM evaluation job is and what it gives back: the seeded perturbation of a
repeat, the job (every method on one session under one repeat) and one method's run.
Plain data, shared by the runner (``slam_runs``) and the store (``slam_run_store``)."""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.data.sequence import Frame, Sequence
from ipr_exp.perception.vslam import SlamSettings


@dataclass(frozen=True)
class Perturbation:
    """Repeat ``repeat``'s seeded change of a session's input (see the module docstring)."""

    repeat: int
    start_frame: int = 0
    noise_std: float = 0.0
    seed: int = 0

    @classmethod
    def of_repeat(cls, repeat: int, start_step_frames: int, noise_std: float,
                  seed: int) -> Perturbation:
        return cls(int(repeat), int(repeat) * int(start_step_frames), float(noise_std),
                   int(seed))

    def frames(self, seq: Sequence, session: str) -> Iterator[Frame]:
        """The frames this repeat sees, noise added (frame indices stay the session's)."""
        if self.start_frame >= len(seq) - 1:
            raise ValueError(f"{seq.path}: repeat {self.repeat} would start at frame "
                             f"{self.start_frame} of {len(seq)}; lower "
                             "ivslam.repeats.start_step_frames or count")
        key = zlib.crc32(session.encode())
        for i in range(self.start_frame, len(seq)):
            fr = seq[i]
            if self.noise_std > 0:
                rng = np.random.default_rng([self.seed, self.repeat, key, i])
                fr = replace(fr, left=self._noisy(fr.left, rng),
                             right=self._noisy(fr.right, rng))
            yield fr

    def _noisy(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noise = rng.standard_normal(img.shape, dtype=np.float32)
        noise *= np.float32(self.noise_std)
        noise += img
        return np.clip(np.rint(noise), 0, 255).astype(np.uint8)


@dataclass
class SlamRun:
    """What the tables and figures need of one run (a ``StereoSlam`` without its map)."""

    method: str
    dataset: str
    trajectory: str
    repeat: int
    metrics: dict[str, float]
    subtrajectories: list[Any]
    failures: list[int]
    frames_tracked: int
    seconds: float  # tracking time without the cost-map net
    net_seconds: float = 0.0
    net_calls: int = 0
    logs: list[Any] = field(default_factory=list)  # kept for repeat 0 only
    last_costmap: np.ndarray | None = None


@dataclass(frozen=True)
class SessionJob:
    """Every method on one session under one repeat's perturbation."""

    order: int
    dataset: str
    trajectory: str
    seq: Sequence
    perturbation: Perturbation
    settings: SlamSettings
    delta_m: float
    model_path: Path | None = None  # the exported cost-map net (None: no IV-SLAM row)
    oracle_scale: Any = None  # introspection.oracle_cost.OracleScale, or None
    pose_oracle: bool = False  # the IV-SLAM (pose oracle) row (needs reference poses)
    keep_logs: bool = False
