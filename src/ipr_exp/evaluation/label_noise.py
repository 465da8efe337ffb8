"""How noisy the supervisory labels are: on the patches that both the supervisory sensor
and ground truth label, the share where the two labels differ. The paper trains I_F on
the supervisory labels only; this says how far they are from the truth they stand for.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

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


@dataclass
class SplitLabelStats:
    """One split's labels: how many of each class, their agreement with ground truth, and
    F's mean absolute depth error against the reference per frame."""

    classes: Sequence[str]
    agreement: LabelAgreement = field(default_factory=LabelAgreement)
    abs_err: list[float] = field(default_factory=list)
    counts: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.counts = np.zeros(len(self.classes), np.int64)

    def add(self, labels: np.ndarray, error_map: np.ndarray,
            gt_labels: np.ndarray | None) -> None:
        """One frame: its supervisory labels, F's error map against the supervisory
        depth and, where the frame has ground truth, the ground-truth labels."""
        if np.isfinite(error_map).any():
            self.abs_err.append(float(np.nanmean(np.abs(error_map))))
        self.counts += np.bincount(labels[labels >= 0], minlength=len(self.classes))
        if gt_labels is not None:
            self.agreement.add(labels, gt_labels)

    def summary(self) -> dict[str, object]:
        """The label stage's ``summary.json`` entry of the split."""
        return {"class_counts": dict(zip(self.classes, self.counts.tolist(), strict=True)),
                "label_noise_rate": self.agreement.noise_rate,
                "compared_patches": self.agreement.total}

    def metrics(self, split: str) -> dict[str, float]:
        out = {f"label_noise_rate_{split}": self.agreement.noise_rate,
               f"depth_mae_vs_reference_{split}": (float(np.mean(self.abs_err))
                                                   if self.abs_err else float("nan"))}
        for name, c in zip(self.classes, self.counts, strict=True):
            out[f"labels_{split}_{name}"] = float(c)
        return out


def pooled_noise_rate(splits: list[tuple[int, float]]) -> float:
    """The noise rate over every split, from each split's (compared patches, noise rate)
    as the label stage's ``summary.json`` records them."""
    agree = sum(n * (1 - rate) for n, rate in splits if n)
    total = sum(n for n, _ in splits)
    return 1 - agree / total if total else float("nan")


__all__ = ["LabelAgreement", "SplitLabelStats", "pooled_noise_rate"]
