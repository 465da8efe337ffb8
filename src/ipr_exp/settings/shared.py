"""Settings that several parts share: the hard-case study and the conformal bounds."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

from ipr_exp.contracts.ranges import Count, Fraction, Positive, Range, Size

#: a component: a node with a ``_target_``, checked against its target's own signature
Component = Any
#: nominal coverages, strictly inside (0, 1)
Coverages = Annotated[list[float], Range(1e-6, 1 - 1e-6)]


@dataclass
class HardCaseEffectsSettings:
    """``conf/evaluation/hard_case_effects.yaml``: a perception function's error inside
    each hard-case tag against untagged pixels."""

    failure_threshold_m: Positive
    bad_px: Positive
    max_depth_m: Positive
    loss_window_frames: Size
    dominant_share: Fraction


@dataclass
class ConformalSettings:
    """Error bounds with a coverage guarantee, calibrated on sessions of their own."""

    enabled: bool
    levels: Coverages
    sessions: Count
    frames_per_session: Size  # 0 = all
    patterns: list[str]


@dataclass
class PixelConformalSettings(ConformalSettings):
    """The learned-stereo study's bounds: per pixel, with adaptive conformal inference."""

    aci_gamma: Annotated[float, Range(1e-6, 1)]  # ACI's step, in (0, 1]
    min_tag_pixels: Count
