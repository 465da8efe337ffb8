"""Figures of the conformal bounds: coverage against width, and ACI along a sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ipr_exp.report.figure_io import save_figure


def coverage_figure(df: pd.DataFrame, path: Path) -> Path:
    """Per split: each method's coverage against its mean interval width at every nominal
    level (split-conformal: filled, ACI: hollow); dotted lines at the levels. A method left
    of another at the same coverage has the more informative intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    splits = list(dict.fromkeys(df["split"]))
    fig, axes = plt.subplots(1, len(splits), figsize=(5.5 * len(splits), 4.2), squeeze=False)
    methods = list(dict.fromkeys(df["method"]))
    colours = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    for ax, split in zip(axes[0], splits, strict=True):
        for level in sorted(set(df["level"])):
            ax.axhline(level, color="0.7", ls=":", lw=1)
        for (method, procedure), g in df[df["split"] == split].groupby(
                ["method", "procedure"], sort=False):
            g = g[np.isfinite(g["width_m"])].sort_values("level")
            if g.empty:
                continue
            filled = procedure == "split"
            ax.plot(g["width_m"], g["coverage"], marker="o", ls="-" if filled else "--",
                    color=colours[method], mfc=colours[method] if filled else "none",
                    label=f"{method}" + ("" if filled else " (ACI)"))
        widths = df.loc[(df["split"] == split) & np.isfinite(df["width_m"]), "width_m"]
        if len(widths) and widths.max() > 5 * widths.min():
            from matplotlib.ticker import ScalarFormatter

            ax.set_xscale("log")
            for axis in (ax.xaxis,):
                axis.set_major_formatter(ScalarFormatter())
                axis.set_minor_formatter(ScalarFormatter())
        ax.set_xlabel("mean interval width (m)")
        ax.set_ylabel("coverage (mean over frames)")
        ax.set_title(f"{split}: conformal intervals")
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def aci_figure(series: dict, path: Path, level: float = 0.9) -> Path:
    """Running coverage along each OOD test sequence at one nominal level: split-conformal
    (dashed) drifts off the level when the frames are not exchangeable with the calibration
    frames; ACI (solid) pulls it back. ``series``: {(split, method, procedure, level):
    per-frame coverage}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    keys = [k for k in series if k[0] == "OOD" and np.isclose(k[3], level)]
    methods = list(dict.fromkeys(k[1] for k in keys))
    colours = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    for split, method, procedure, _ in keys:
        per = np.asarray(series[(split, method, procedure, level)], dtype=float)
        per = np.where(np.isfinite(per), per, np.nan)
        run = np.nancumsum(per) / np.maximum(np.cumsum(np.isfinite(per)), 1)
        ax.plot(np.arange(1, len(run) + 1), run, color=colours[method],
                ls="-" if procedure == "ACI" else "--",
                label=f"{method} ({'ACI' if procedure == 'ACI' else 'split'})")
    ax.axhline(level, color="k", lw=1, ls=":", label=f"target {level:.0%}")
    ax.set_xlabel("OOD test frame (in sequence order)")
    ax.set_ylabel("running coverage")
    ax.set_title(f"Out of distribution: coverage along the sequence at {level:.0%} nominal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
