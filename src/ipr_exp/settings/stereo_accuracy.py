"""The stereo-accuracy study's settings (``conf/experiment/stereo_accuracy.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from ipr_exp.contracts.ranges import Size
from ipr_exp.settings.shared import Component


@dataclass
class StereoAccuracySettings:
    """A perception function measured against ground truth, beside a reference."""

    perception: Component
    reference: Component
    max_frames_per_session: Size  # 0 = all
