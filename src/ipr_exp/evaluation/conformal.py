"""Error bounds with a coverage guarantee: conformal intervals around a depth estimate.

An introspection function's sigma says how wrong an estimate may be; conformal prediction
turns it into an interval ``estimate +- q sigma`` that holds at a stated rate, whatever
sigma's own calibration. The nonconformity score of a pixel is ``|error| / sigma``
(normalised, so a method whose sigma ranks pixels well gets narrow intervals where it is
sure and wide ones where it is not).

**The exchangeable unit is the frame, not the pixel.** Pixels of one frame share their
lighting, weather and scene, so their errors are correlated and a per-pixel split-conformal
quantile would claim more than it can. We use conformal risk control (Angelopoulos et al.
2022) with frames as the units and each frame's *miscoverage* (the share of its in-range
pixels outside the interval, a loss in [0, 1] that falls as q grows) as the risk: with n
calibration frames exchangeable with a test frame,

    E[share of the test frame's pixels outside +- q sigma] <= alpha

(expectation over the calibration frames and the test frame). It says nothing about one
pixel or one frame, and nothing once the test frames are not exchangeable with the
calibration frames (another environment: out of distribution). There, adaptive conformal
inference (Gibbs and Candes 2021) updates the level along the test sequence after each
frame's errors are known, and keeps the long-run miscoverage within
``(max(alpha, 1 - alpha) + gamma) / (gamma T)`` of alpha for any sequence of T frames.

Conformal libraries (crepes, MAPIE, TorchCP) treat every calibration point as exchangeable,
so their regressors would pool pixels; the frame-level risk-control quantile is a few lines
of numpy, written here deliberately. IVOA's patch classes use crepes (``class_sets``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

#: a level's interval is infinite when the calibration set is too small for it
INFINITE = float("inf")


@dataclass(frozen=True)
class FrameScores:
    """The normalised scores ``|error| / sigma`` of one frame's in-range pixels."""

    scores: np.ndarray

    @classmethod
    def of(cls, estimate: np.ndarray, sigma: np.ndarray, truth: np.ndarray,
           in_range: np.ndarray) -> FrameScores:
        err = np.abs(np.asarray(estimate, np.float64) - truth)[in_range]
        sig = np.asarray(sigma, np.float64)[in_range]
        return cls(err / np.maximum(sig, 1e-12))

    def miscoverage(self, q: float) -> float:
        """The share of the frame's pixels outside ``+- q sigma`` (0 for an empty frame)."""
        return float((self.scores > q).mean()) if self.scores.size else 0.0


class RiskControlQuantile:
    """The conformal risk-control quantile of a calibration set of frames: for a level
    alpha, the smallest q whose calibration risk passes ``(sum_i L_i(q) + 1) / (n + 1) <=
    alpha`` (L_i: frame i's miscoverage, bounded by 1 for the unseen test frame)."""

    def __init__(self, frames: Iterable[FrameScores]) -> None:
        kept = [f.scores for f in frames if f.scores.size]
        if not kept:
            raise ValueError("conformal calibration: no frame has an in-range pixel")
        self.n = len(kept)
        weights = np.concatenate([np.full(s.size, 1.0 / s.size) for s in kept])
        values, inverse = np.unique(np.concatenate(kept), return_inverse=True)
        per_value = np.bincount(inverse, weights=weights)
        self._values = values
        # tail[k]: summed miscoverage of the calibration frames at q = values[k]
        self._tail = np.maximum(self.n - np.cumsum(per_value), 0.0)

    def min_frames(self, alpha: float) -> int:
        """Calibration frames a finite interval at level alpha needs: (n + 1) alpha >= 1."""
        return int(np.ceil(1.0 / alpha - 1.0 - 1e-9))

    def q(self, alpha: float) -> float:
        """The interval's half-width in sigmas at miscoverage ``alpha``: infinite where the
        calibration set is too small (or alpha <= 0), 0 where alpha >= 1."""
        if alpha >= 1.0:
            return 0.0
        budget = (self.n + 1) * alpha - 1.0
        if budget < 0:
            return INFINITE
        # the tail falls with k: the first k whose tail fits the budget
        k = int(np.searchsorted(-self._tail, -budget, side="left"))
        return float(self._values[min(k, len(self._values) - 1)])


@dataclass(frozen=True)
class Coverage:
    """How an interval rule did on a test split's frames."""

    coverage: float        # mean over frames of the share of pixels inside (guaranteed)
    pixel_coverage: float  # pooled over every pixel
    width_m: float         # mean full width 2 q sigma over the pixels (m)
    median_width_m: float
    infinite_frames: int   # frames whose interval was infinite
    per_frame: np.ndarray  # each frame's coverage, in sequence order


def _summarise(inside: list[np.ndarray], widths: list[np.ndarray]) -> Coverage:
    per_frame = np.array([c.mean() if c.size else np.nan for c in inside])
    pooled = np.concatenate(inside) if inside else np.zeros(0, bool)
    w = np.concatenate(widths) if widths else np.zeros(0)
    return Coverage(
        coverage=float(np.nanmean(per_frame)) if np.isfinite(per_frame).any() else np.nan,
        pixel_coverage=float(pooled.mean()) if pooled.size else np.nan,
        width_m=float(w.mean()) if w.size else np.nan,
        median_width_m=float(np.median(w)) if w.size else np.nan,
        infinite_frames=int(sum(1 for x in widths if x.size and not np.isfinite(x).all())),
        per_frame=per_frame)


def split_conformal(frames: Sequence[FrameScores], sigmas: Sequence[np.ndarray],
                    quantile: RiskControlQuantile, alpha: float) -> Coverage:
    """One q for every test frame (the calibration set's): valid where the test frames are
    exchangeable with the calibration frames."""
    q = quantile.q(alpha)
    inside = [f.scores <= q for f in frames]
    widths = [2.0 * q * np.asarray(s, np.float64) for s in sigmas]
    return _summarise(inside, widths)


def adaptive_conformal(frames: Sequence[FrameScores], sigmas: Sequence[np.ndarray],
                       quantile: RiskControlQuantile, alpha: float, gamma: float
                       ) -> tuple[Coverage, np.ndarray]:
    """ACI along the frames in sequence order: frame t's interval uses level alpha_t, and
    once its errors are known ``alpha_{t+1} = alpha_t + gamma (alpha - miscoverage_t)``.
    Returns the coverage and the levels alpha_t used."""
    a = float(alpha)
    levels, inside, widths = [], [], []
    for f, s in zip(frames, sigmas, strict=True):
        levels.append(a)
        q = quantile.q(a)
        inside.append(f.scores <= q)
        widths.append(2.0 * q * np.asarray(s, np.float64))
        a += gamma * (alpha - f.miscoverage(q))
    return _summarise(inside, widths), np.array(levels)


def aci_bound(alpha: float, gamma: float, frames: int) -> float:
    """Gibbs and Candes' deterministic bound on |long-run miscoverage - alpha| after
    ``frames`` steps, for any sequence."""
    return (max(alpha, 1.0 - alpha) + gamma) / (gamma * max(frames, 1))


def tag_coverage(frames: Sequence[FrameScores], tags: Sequence[np.ndarray], q_per_frame:
                 Sequence[float], names: Sequence[str], min_pixels: int
                 ) -> dict[str, float]:
    """Pooled coverage inside each hard-case tag (``tags``: each frame's tag bits at its
    in-range pixels, bit k = ``names[k]``); tags with fewer than ``min_pixels`` pixels are
    left out (too few to say where the guarantee breaks)."""
    inside: dict[str, int] = {}
    total: dict[str, int] = {}
    for f, t, q in zip(frames, tags, q_per_frame, strict=True):
        ok = f.scores <= q
        bits = np.asarray(t).astype(np.int64)
        for k, name in enumerate(names):
            m = (bits >> k) & 1 == 1
            if m.any():
                inside[name] = inside.get(name, 0) + int(ok[m].sum())
                total[name] = total.get(name, 0) + int(m.sum())
    return {n: inside[n] / total[n] for n in total if total[n] >= min_pixels}


def class_sets(cal_probs: np.ndarray, cal_labels: np.ndarray, test_probs: np.ndarray,
               confidence: float) -> np.ndarray:
    """Class-conditional (Mondrian, label-conditional) conformal prediction sets over
    classes: each class k is in a test sample's set when its p-value among the
    calibration samples *of class k* is at least 1 - confidence, so the set contains the
    true class at the stated rate for every class separately. Nonconformity: 1 - p(k).
    Returns a (samples, classes) 0/1 array."""
    from crepes import ConformalClassifier

    n, k = test_probs.shape
    cal_alpha = 1.0 - cal_probs[np.arange(len(cal_labels)), cal_labels]
    cc = ConformalClassifier().fit(cal_alpha, bins=np.asarray(cal_labels))
    sets = np.zeros((n, k), dtype=np.int64)
    present = set(np.unique(cal_labels).tolist())
    for c in range(k):
        if c not in present:  # no calibration sample: the class is always in the set
            sets[:, c] = 1
            continue
        sets[:, c] = cc.predict_set((1.0 - test_probs[:, c])[:, None],
                                    bins=np.full(n, c), confidence=confidence,
                                    smoothing=False)[:, 0]
    return sets
