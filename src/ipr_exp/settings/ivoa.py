"""The obstacle-avoidance study's settings (``conf/experiment/ivoa.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from ipr_exp.contracts.ranges import Fraction, Range, Size
from ipr_exp.settings.shared import Component, ConformalSettings, HardCaseEffectsSettings


@dataclass
class ClusteringSettings:
    """The error clusters of IVOA's failures (k-means over patch features, t-SNE)."""

    k: Size  # 0 = chosen by silhouette within [k_min, k_max]
    k_min: Annotated[int, Range(2, at_most="k_max")]
    k_max: Annotated[int, Range(2)]
    max_points: Annotated[int, Range(2)]
    min_tag_frac: Fraction
    perplexity: Annotated[float, Range(1)]
    frame_wide_tags: list[str]


@dataclass
class IvoaSettings:
    """SGBM, the obstacle detector, the cross-sensor labeler and the patch classifier,
    and the operating point at which introspection acts."""

    perception: Component
    obstacles: Component
    labeler: Component
    introspection: Component
    hard_case_effects: HardCaseEffectsSettings
    max_frames_per_session: Size  # 0 = all
    val_fraction: Fraction
    #: a missed obstacle costs at least a false one
    missed_obstacle_cost: Annotated[float, Range(1)]
    conformal: ConformalSettings
    clustering: ClusteringSettings
