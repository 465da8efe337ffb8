"""The learned-stereo study's settings (``conf/experiment/stereo_uncertainty.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from ipr_exp.contracts.ranges import (
    Count,
    Fraction,
    ImageSize,
    LearningRate,
    NonNegative,
    Positive,
    Range,
    Size,
)
from ipr_exp.settings.shared import Component, HardCaseEffectsSettings, PixelConformalSettings


@dataclass
class DegenerateSettings:
    """When a table cannot rank methods: too few or too many failures, or an F too poor."""

    min_failure_rate: Annotated[float, Range(0, 1, at_most="max_failure_rate")]
    max_failure_rate: Fraction
    max_perception_epe_px: Positive


@dataclass
class WeightsSettings:
    """F's committed members: where they are read from and written to (null: none)."""

    init: str | None
    export: str | None


@dataclass
class ScheduleSettings:
    """How long and on what F and I_F train (``conf/profile/*`` set it per profile)."""

    train_frames_per_session: Size  # 0 = all
    eval_frames_per_session: Count
    crop_height: ImageSize
    crop_width: ImageSize
    stereo_crop: Annotated[list[int], Range(8)]
    stereo_epochs: Count
    stereo_steps_per_epoch: Size  # 0 = one pass over the frames
    stereo_batch_size: Count
    stereo_lr: LearningRate
    stereo_weight_decay: NonNegative
    stereo_augment: NonNegative
    stereo_val_sessions: Size
    introspection_members: Count
    introspection_epochs: Count
    introspection_lr: LearningRate
    introspection_batch_size: Count
    calibration_frames: Size


@dataclass
class StereoUncertaintySettings:
    """F (the learned stereo net), SGBM beside it, I_F and the baselines it is compared
    with, how they train, and how their error distributions are scored."""

    perception: Component
    sgbm: Component
    introspection: Component
    labeler: Component
    ipr: Component
    mc_dropout: Component
    ensemble: Component
    kg: Component
    evaluation: Component
    compute_cost: Component
    hard_case_effects: HardCaseEffectsSettings
    methods: list[str]
    degenerate: DegenerateSettings
    stereo_members: Count
    weights: WeightsSettings
    conformal: PixelConformalSettings
    schedule: ScheduleSettings
