"""The headline metrics of one seed's results folder, in long form (metric name, value).

Each replicate job writes the usual tables; this reads the numbers the paper's claims are
about from them, named ``<table>/<row key>/<column>`` (e.g. ``stereo/ID/IPr/nll``,
``slam/challenging/IV-SLAM/trans_err_pct``), so seeds can be lined up metric by metric.
A table a seed did not write (an experiment not run) contributes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class TableSpec:
    """Which rows and columns of one result table are headline metrics."""

    prefix: str                       # first part of the metric name
    stem: str                         # the table's file stem
    keys: tuple[str, ...]             # columns that name a row (in the metric name)
    values: tuple[str, ...]           # the numbers kept
    where: tuple[tuple[str, str], ...] = ()  # rows kept: column == value
    split: str | None = None          # a split named by the file, not by a column


SPECS: tuple[TableSpec, ...] = (
    TableSpec("stereo", "failure_prediction_id", ("method",),
              ("nll", "f1", "precision", "recall", "ause_m", "auroc"), split="ID"),
    TableSpec("stereo", "failure_prediction_ood", ("method",),
              ("nll", "f1", "precision", "recall", "ause_m", "auroc"), split="OOD"),
    TableSpec("accuracy", "perception_accuracy", ("split", "method"),
              ("epe", "bad_2", "failure_rate")),
    TableSpec("cost", "compute_cost", ("method",),
              ("time_ms", "memory_mb", "time_ratio_vs_ipr", "memory_ratio_vs_ipr")),
    TableSpec("conformal", "conformal_coverage", ("split", "procedure", "method"),
              ("coverage", "width_m"), where=(("level", "0.9"),)),
    TableSpec("ivoa", "ivoa_classification", ("split", "class"), ("f1", "auroc", "nll"),
              where=(("reference", "ground_truth"),)),
    TableSpec("ivoa_errors", "ivoa_obstacle_errors", ("split", "method"),
              ("false_per_100m", "missed_per_100m", "errors_per_100m"),
              where=(("reference", "ground_truth"),)),
    TableSpec("slam", "slam_aggregate", ("dataset", "method"),
              ("trans_err_pct", "rot_err_deg_per_m", "failures", "mdbf_m")),
)


def read_seed_metrics(folder: Path, specs: tuple[TableSpec, ...] = SPECS) -> dict[str, float]:
    """Every headline metric one seed's results folder holds (finite or NaN)."""
    out: dict[str, float] = {}
    for spec in specs:
        path = Path(folder) / f"{spec.stem}.csv"
        if not path.is_file():
            continue
        try:
            df = pd.read_csv(path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: not a readable table ({e})") from e
        for col, value in spec.where:
            if col in df.columns:
                df = df[df[col].astype(str) == value]
        keys = [k for k in spec.keys if k in df.columns]
        if len(keys) != len(spec.keys):
            raise ValueError(f"{path}: missing key column(s) "
                             f"{sorted(set(spec.keys) - set(keys))}")
        for row in df.to_dict("records"):
            name = [spec.prefix, *([spec.split] if spec.split else []),
                    *(str(row[k]) for k in keys)]
            for col in spec.values:
                if col in row:
                    v = pd.to_numeric(row[col], errors="coerce")
                    out["/".join([*name, col])] = float(v) if np.isfinite(v) else float("nan")
    return out


__all__ = ["SPECS", "TableSpec", "read_seed_metrics"]
