"""How much of a drive IV-SLAM's labeler labels: each frame's labelling status (labelled,
or why not: the pose gate, too few features, an empty mask) and the share of tracked
keyframes that got a label (issue 25 asks >= 70 % on a real drive)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd

#: the label index's columns (``labels/index.csv``: one row per labelled frame)
INDEX_COLUMNS = ["session", "frame", "image", "right", "costmap", "mask", "features",
                 "mean_label", "gate_chi2"]


@dataclass
class LabelCoverage:
    """Frames by labelling status, tracked keyframes and those labelled, and the index
    rows of the labelled frames."""

    status_counts: dict[str, int] = field(default_factory=dict)
    keyframes: int = 0
    labelled_keyframes: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)

    def count(self, status: str) -> None:
        self.status_counts[status] = self.status_counts.get(status, 0) + 1

    @property
    def coverage(self) -> float:
        return self.labelled_keyframes / max(self.keyframes, 1)

    def index(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=INDEX_COLUMNS)

    def metrics(self) -> dict[str, float]:
        return {"labelled_frames": len(self.rows), "keyframes": self.keyframes,
                "labelled_keyframes": self.labelled_keyframes,
                "keyframe_coverage": self.coverage,
                **{f"frames_{k}": v for k, v in self.status_counts.items()}}

    def table(self) -> pd.DataFrame:
        """``ivslam_labels.csv``: one row for the whole labelled set."""
        return pd.DataFrame([{"frames": sum(self.status_counts.values()),
                              "labelled_frames": len(self.rows), "keyframes": self.keyframes,
                              "labelled_keyframes": self.labelled_keyframes,
                              "keyframe_coverage": self.coverage, **self.status_counts}])
