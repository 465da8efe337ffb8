"""The learned-stereo failure-prediction study as an evaluator the stage driver feeds split
by split: every method's rows scored by :class:`FailurePrediction`, the curves of the
sparsification and reliability figures, and one qualitative panel per split. The driver
(``experiments/stereo_uncertainty.py``) only loads, loops and writes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ipr_exp.evaluation.failure_prediction import METRIC_COLUMNS, FailurePrediction
from ipr_exp.report.stereo_figures import (
    qualitative_figure,
    reliability_figure,
    sparsification_figure,
)

#: the qualitative figure's first row: where F really fails
GT_ROW = "Ground truth (F)"


def merged_order(orders: list[list[str]]) -> list[str]:
    """Row names of several splits in one order: each new name right after the name it
    follows in its own split (IPr-Ensemble after IPr)."""
    out: list[str] = []
    for names in orders:
        for i, name in enumerate(names):
            if name not in out:
                out.insert(out.index(names[i - 1]) + 1 if i else 0, name)
    return out


@dataclass
class FailureStudy:
    """Every split's failure-prediction table, metrics ``<split>/<row>/<metric>`` and the
    figures' inputs."""

    ev: FailurePrediction
    metrics: dict[str, float] = field(default_factory=dict)
    curves: dict[str, dict] = field(default_factory=dict)
    sparse: dict[str, dict] = field(default_factory=dict)
    panels: list[dict[str, Any]] = field(default_factory=list)
    orders: list[list[str]] = field(default_factory=list)

    def add_split(self, tag: str, data: dict[str, np.ndarray], outputs: list[Any]
                  ) -> pd.DataFrame:
        """Score ``outputs`` (the methods' MethodOutput rows) on one split's perceive
        arrays; return the split's table, the paper's columns first."""
        ev = self.ev
        self.orders.append([o.row for o in outputs])
        frame = len(data["left"]) // 2
        gt = data["depth"]
        table, panel_rows = [], {}
        for out in outputs:
            scored = ev.score(out.estimate, out.distribution, gt)
            self.sparse.setdefault(out.row, {})[tag] = scored.sparsification
            self.curves.setdefault(out.row, {})[tag] = scored.reliability
            table.append({"method": out.row, **scored.metrics})
            self.metrics.update({f"{tag}/{out.row}/{key}": v
                                 for key, v in scored.metrics.items()})
            panel_rows[out.row] = ev.predicted_failures(out.estimate, out.distribution, gt,
                                                        frame)
        in_range = ev.in_range(gt[frame], data["f_depth"][frame])
        with np.errstate(invalid="ignore"):
            gt_fail = np.abs(data["f_depth"][frame] - gt[frame]) > ev.threshold_m
        self.panels.append({"title": f"{tag}: {data['name'][frame]}",
                            "image": data["left"][frame], "in_range": in_range,
                            "rows": {GT_ROW: gt_fail & in_range, **panel_rows}})
        df = pd.DataFrame(table)
        return df[METRIC_COLUMNS + [c for c in df.columns if c not in METRIC_COLUMNS]]

    def f_failure_rate(self, data: dict[str, np.ndarray]) -> float:
        """F's own failure rate on a split's in-range pixels (the degenerate check's)."""
        gt = data["depth"]
        ok = self.ev.in_range(gt, data["f_depth"])
        return self.ev.failure_rate((data["f_depth"] - gt)[ok])

    def write_figures(self, results_dir: Path) -> list[Path]:
        """Sparsification, qualitative (the rows of every split: a method may report on
        one split only) and reliability figures."""
        paths = [results_dir / f"failure_{n}.png"
                 for n in ("sparsification", "qualitative", "reliability")]
        sparsification_figure(self.sparse, str(paths[0]))
        rows = [GT_ROW, *merged_order(self.orders)]
        for panel in self.panels:
            panel["rows"] = {r: panel["rows"].get(r, np.zeros_like(panel["in_range"]))
                             for r in rows}
        qualitative_figure(self.panels, str(paths[1]))
        reliability_figure(self.curves, str(paths[2]))
        return paths
