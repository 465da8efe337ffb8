"""The sentences REPORT.md puts under ``ivoa_obstacle_errors``: false and missed obstacles
are read apart, and a rise in missed obstacles is never called an improvement.

A missed obstacle is what drives a robot into something; a false one only stops it. A
drop in the total can hide more missed obstacles (dropping SGBM obstacles at a low p(FP)
removes real ones too), so each kind gets its own sentence and the verdict follows the
missed ones.
"""

from __future__ import annotations

import math

import pandas as pd

RAW, ACTED = "SGBM", "SGBM + introspection"


def _change(before: float, after: float) -> str:
    if before <= 0:
        return f"{before:.0f} -> {after:.0f}"
    return f"{before:.0f} -> {after:.0f} ({100 * (after - before) / before:+.0f} %)"


def obstacle_verdicts(df: pd.DataFrame) -> list[str]:
    """Markdown bullets, one per (split, reference) with both rows."""
    need = {"split", "method", "false_per_100m", "missed_per_100m"}
    if not need <= set(df.columns):
        return []
    keys = ["split", "reference"] if "reference" in df.columns else ["split"]
    lines = []
    for key, g in df.groupby(keys, sort=False):
        rows = {m: r for m, r in zip(g["method"], g.to_dict("records"), strict=True)}
        if RAW not in rows or ACTED not in rows:
            continue
        a, b = rows[RAW], rows[ACTED]
        fa, fb = float(a["false_per_100m"]), float(b["false_per_100m"])
        ma, mb = float(a["missed_per_100m"]), float(b["missed_per_100m"])
        where = " / ".join(f"`{k}`" for k in (key if isinstance(key, tuple) else (key,)))
        if mb > ma:
            verdict = ("more real obstacles are missed, so this is not an improvement for a "
                       "robot that must not drive into one, whatever the total")
        elif mb < ma and fb > fa:
            verdict = "fewer missed obstacles at the price of more false ones"
        elif fb < fa or mb < ma:
            verdict = "fewer of one kind and no more of the other"
        else:
            verdict = "no fewer obstacle errors of either kind"
        cost = float(b.get("missed_cost", float("nan")))
        priced = ""
        if math.isfinite(cost):
            priced = (f" Priced as the operating point was chosen (a missed obstacle = "
                      f"{cost:g} false ones): {_change(fa + cost * ma, fb + cost * mb)}.")
        lines.append(f"- {where}: false obstacles per 100 m {_change(fa, fb)}; missed "
                     f"obstacles per 100 m {_change(ma, mb)}: {verdict}.{priced}")
    if not lines:
        return []
    return ["Acting on introspection, read per kind of error (a missed obstacle is the one "
            "that hurts):", "", *lines, ""]
