"""How noisy the supervisory labels are: on the patches that both the supervisory sensor
and ground truth label, the share where the two labels differ. The paper trains I_F on
the supervisory labels only; this says how far they are from the truth they stand for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LabelAgreement:
    """Patches compared and agreed over the frames of one split."""

    agree: int = 0
    total: int = 0

    def add(self, labels: np.ndarray, gt_labels: np.ndarray) -> None:
        """One frame's supervisory and ground-truth patch labels (negative: unlabelled)."""
        both = (gt_labels >= 0) & (labels >= 0)
        self.agree += int((gt_labels[both] == labels[both]).sum())
        self.total += int(both.sum())

    @property
    def noise_rate(self) -> float:
        """Share of compared patches whose labels differ (NaN when none was compared)."""
        return 1.0 - self.agree / self.total if self.total else float("nan")


def pooled_noise_rate(splits: list[tuple[int, float]]) -> float:
    """The noise rate over every split, from each split's (compared patches, noise rate)
    as the label stage's ``summary.json`` records them."""
    agree = sum(n * (1 - rate) for n, rate in splits if n)
    total = sum(n for n, _ in splits)
    return 1 - agree / total if total else float("nan")


__all__ = ["LabelAgreement", "pooled_noise_rate"]
