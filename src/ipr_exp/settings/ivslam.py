"""The IV-SLAM study's settings (``conf/ivslam_eval/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from ipr_exp.contracts.ranges import Count, Fraction, Positive, Range, Size
from ipr_exp.settings.shared import Component, HardCaseEffectsSettings

#: a quantile of a training distribution, below the upper one
LowQuantile = Annotated[float, Range(0, 1, at_most="high_quantile")]


@dataclass
class EasySettings:
    """The easy preset (KITTI's role): IV-SLAM must not be worse than ORB-SLAM on it."""

    enabled: bool
    sessions: Count


@dataclass
class TestbedSettings:
    """The long SLAM-only test sessions (no IVOA or stereo-net work on them)."""

    enabled: bool
    sessions: Annotated[dict[str, int], Range(0)]  # per environment
    frames_per_session: Annotated[int, Range(2)]


@dataclass
class RepeatsSettings:
    """Each method's repeats per test session under a seeded perturbation."""

    count: Count
    start_step_frames: Size
    noise_std: Annotated[float, Range(0, 255)]  # 0 = no sensor noise
    workers: Count
    bootstrap: Count


@dataclass
class Switch:
    enabled: bool


@dataclass
class QuantileMapSettings:
    """A fixed monotone map of an error to a cost in [0, 1], from two quantiles of the
    training sessions' errors (the oracle's cost, the learned cost's calibration)."""

    enabled: bool
    low_quantile: LowQuantile
    high_quantile: Fraction


@dataclass
class IvslamSettings:
    """ORB-SLAM's settings, the spatio-temporal labeler, the cost-map net, and how the
    trajectories are compared."""

    perception: Component
    labeler: Component
    introspection: Component
    hard_case_effects: HardCaseEffectsSettings
    holdout: str | None  # leave-one-out fold "<env>/<session>"
    delta_m: Positive
    ranking_shuffles: Count
    easy: EasySettings
    testbed: TestbedSettings
    repeats: RepeatsSettings
    pose_oracle: Switch
    oracle: QuantileMapSettings
    calibration: QuantileMapSettings
