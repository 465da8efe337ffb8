"""The conformal coverage table: every method's intervals, calibrated on held-out frames,
scored on the ID and OOD test frames (split-conformal and, along each test sequence,
adaptive conformal inference)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ipr_exp.evaluation.conformal import (
    FrameScores,
    RiskControlQuantile,
    aci_bound,
    adaptive_conformal,
    split_conformal,
    tag_coverage,
)

#: conformal_coverage.csv's columns, in order
COLUMNS = ["method", "split", "procedure", "level", "coverage", "pixel_coverage", "width_m",
           "median_width_m", "infinite_frames", "worst_tag", "worst_tag_coverage",
           "calibration_frames", "frames", "q_sigmas", "aci_bound"]

#: the row that uses no introspection: the same interval width at every pixel
CONSTANT_ROW = "Constant width"


@dataclass(frozen=True)
class Row:
    """One method's estimate and predicted sigma over a split's frames (N, H, W)."""

    name: str
    estimate: np.ndarray
    sigma: np.ndarray


@dataclass
class ConformalStudy:
    """``levels``: nominal coverages; ``aci_gamma``: ACI's step; ``in_range``: which pixels
    are scored (the failure tables' range: ground truth within range, estimate finite)."""

    levels: Sequence[float]
    aci_gamma: float
    min_tag_pixels: int
    in_range: Callable[[np.ndarray, np.ndarray], np.ndarray]
    quantiles: dict[str, RiskControlQuantile] = field(default_factory=dict)

    def _frames(self, row: Row, truth: np.ndarray) -> tuple[list[FrameScores], list, list]:
        frames, sigmas, masks = [], [], []
        for j in range(len(truth)):
            ok = self.in_range(truth[j], row.estimate[j])
            frames.append(FrameScores.of(row.estimate[j], row.sigma[j], truth[j], ok))
            sigmas.append(np.asarray(row.sigma[j], np.float64)[ok])
            masks.append(ok)
        return frames, sigmas, masks

    def calibrate(self, rows: Sequence[Row], truth: np.ndarray) -> None:
        """Each row's risk-control quantile from the calibration frames."""
        for row in rows:
            frames, _, _ = self._frames(row, truth)
            self.quantiles[row.name] = RiskControlQuantile(frames)

    def score(self, split: str, rows: Sequence[Row], truth: np.ndarray, tags: np.ndarray,
              tag_names: Sequence[str], adaptive: bool) -> tuple[list[dict], dict]:
        """The table's rows for one test split, and each (method, level)'s coverage along
        the sequence (``{(method, procedure, level): per-frame coverage}``) for the figure.
        Rows without a calibrated quantile (a method that reports on other splits only)
        are skipped."""
        out, series = [], {}
        for row in rows:
            quantile = self.quantiles.get(row.name)
            if quantile is None:
                continue
            frames, sigmas, masks = self._frames(row, truth)
            frame_tags = [tags[j][m] for j, m in enumerate(masks)]
            for level in self.levels:
                alpha = 1.0 - float(level)
                q = quantile.q(alpha)
                runs = [("split", split_conformal(frames, sigmas, quantile, alpha),
                         [q] * len(frames), q)]
                if adaptive:
                    cov, used = adaptive_conformal(frames, sigmas, quantile, alpha,
                                                   self.aci_gamma)
                    runs.append(("ACI", cov, [quantile.q(a) for a in used], np.nan))
                for procedure, cov, qs, q_row in runs:
                    by_tag = tag_coverage(frames, frame_tags, qs, tag_names,
                                          self.min_tag_pixels)
                    worst = min(by_tag, key=by_tag.get) if by_tag else ""
                    out.append({
                        "method": row.name, "split": split, "procedure": procedure,
                        "level": float(level), "coverage": cov.coverage,
                        "pixel_coverage": cov.pixel_coverage, "width_m": cov.width_m,
                        "median_width_m": cov.median_width_m,
                        "infinite_frames": cov.infinite_frames, "worst_tag": worst,
                        "worst_tag_coverage": by_tag[worst] if worst else np.nan,
                        "calibration_frames": quantile.n, "frames": len(frames),
                        "q_sigmas": q_row,
                        "aci_bound": (aci_bound(alpha, self.aci_gamma, len(frames))
                                      if procedure == "ACI" else np.nan)})
                    series[(row.name, procedure, float(level))] = cov.per_frame
        return out, series


def width_at_coverage(rows, target: float) -> float:
    """A method's mean width where its measured coverage reaches ``target``, interpolated
    (in log width) between the levels' split-conformal rows: widths compared at matched
    coverage, which is what "narrow at the rate" means; NaN outside the measured range."""
    g = rows[np.isfinite(rows["width_m"])].sort_values("coverage")
    cov, width = g["coverage"].to_numpy(float), g["width_m"].to_numpy(float)
    if len(g) < 2 or not cov[0] <= target <= cov[-1]:
        return float("nan")
    return float(np.exp(np.interp(target, cov, np.log(width))))


def informative_verdicts(df, level: float, tolerance: float = 0.01) -> list[str]:
    """Which methods' split-conformal intervals are informative at ``level``: reaching the
    coverage (within ``tolerance``) narrower than the constant-width interval, against
    those that reach it only by being as wide, and those that miss it; then what ACI does
    for the ones that miss (one line per split)."""
    lines = []
    at = df[np.isclose(df["level"], level)]
    for split, g in at[at["procedure"] == "split"].groupby("split", sort=False):
        const = g[g["method"] == CONSTANT_ROW]
        if const.empty:
            continue
        c_width, c_cov = float(const["width_m"].iloc[0]), float(const["coverage"].iloc[0])
        rest = g[g["method"] != CONSTANT_ROW]
        reach = rest[rest["coverage"] >= level - tolerance]
        miss = rest[rest["coverage"] < level - tolerance].sort_values("width_m")
        narrow = reach[reach["width_m"] < c_width].sort_values("width_m")
        wide = reach[reach["width_m"] >= c_width]
        parts = [f"**{split}, {level:.0%} nominal**: the constant-width interval is "
                 f"{c_width:.2f} m wide at {c_cov:.1%}."]
        if len(narrow):
            parts.append("Informative (the coverage, narrower): " + ", ".join(
                f"{r.method} {r.width_m:.2f} m at {r.coverage:.1%}"
                for r in narrow.itertuples()) + ".")
        if len(wide):
            parts.append("Reach the coverage only by being as wide or wider: " + ", ".join(
                f"{r.method} {r.width_m:.2f} m" for r in wide.itertuples()) + ".")
        if len(miss):
            why = (" The constant-width interval misses it too: these test frames are "
                   "harder than the calibration mix (not exchangeable with it), which no "
                   "sigma can undo; compare widths, not coverage, among these rows."
                   if c_cov < level - tolerance else "")
            parts.append(f"Miss it by more than {tolerance:.0%}: " + ", ".join(
                f"{r.method} {r.coverage:.1%} at {r.width_m:.2f} m"
                for r in miss.itertuples()) + "." + why)
        split_rows = df[(df["procedure"] == "split") & (df["split"] == split)]
        matched = {m: width_at_coverage(r, level)
                   for m, r in split_rows.groupby("method", sort=False)}
        matched = {m: w for m, w in matched.items() if np.isfinite(w)}
        if matched:
            parts.append(f"Width where the measured coverage is {level:.0%} (interpolated "
                         "between levels): " + ", ".join(
                             f"{m} {w:.2f} m" for m, w in sorted(matched.items(),
                                                                 key=lambda kv: kv[1]))
                         + ".")
        aci = at[(at["procedure"] == "ACI") & (at["split"] == split)
                 & at["method"].isin(miss["method"])]
        if len(aci):
            close = aci[(aci["coverage"] - level).abs() <= tolerance]
            parts.append(f"With ACI along the sequence: {len(close)} of {len(aci)} of those "
                         f"within {tolerance:.0%} of the level (" + ", ".join(
                             f"{r.method} {r.coverage:.1%}" for r in aci.itertuples())
                         + ").")
        lines.append(" ".join(parts))
    return lines
