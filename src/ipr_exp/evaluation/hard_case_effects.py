"""How much each hard case hurts each perception function, measured on our own runs.

The paper's premise is that perception fails *because of* identifiable things in the
input. This module turns that into numbers: a perception function's error inside the
pixels (or features) carrying one hard-case tag, against pixels carrying no tag at all,
on the same frames. Rows of ``hard_case_effects.csv`` (long format):

``tag, perception, split, metric, error_in_tag, error_untagged, ratio, support_in_tag,
support_untagged``

Metrics: ``failure_rate`` (|depth error| > 1 m, a missing estimate counts as a failure),
``bad_2`` (disparity error > 2 px, missing counted as bad, as Middlebury does),
``reproj_err_px`` (a SLAM feature's reprojection error against ground-truth 3D points and
poses) and ``loss_share`` (share of tracking losses whose preceding frames the tag
dominates; "untagged" there is the share dominated by no tag).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

UNTAGGED = "untagged"
#: untagged pixels with visible texture: where a matcher is expected to work
UNTAGGED_TEXTURED = "untagged_textured"
COLUMNS = ["tag", "perception", "split", "metric", "error_in_tag", "error_untagged", "ratio",
           "support_in_tag", "support_untagged"]


def textured_mask(left: np.ndarray, window: int = 7, min_std: float = 4.0) -> np.ndarray:
    """Pixels whose grey-level standard deviation in a window reaches `min_std` (0-255)."""
    grey = left if left.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(left),
                                                    cv2.COLOR_RGB2GRAY)
    g = grey.astype(np.float32)
    mean = cv2.blur(g, (window, window))
    sq = cv2.blur(g * g, (window, window))
    return np.sqrt(np.maximum(sq - mean * mean, 0.0)) >= min_std


@dataclass
class PixelEffects:
    """Accumulates per-tag pixel counts of failures and bad-2 pixels over frames, per
    session: a tag's error is compared with the untagged pixels of the sessions that have
    both, never with another session's (another place, light and weather)."""

    names: list[str]  # tag name of bit i
    failure_threshold_m: float = 1.0
    bad_px: float = 2.0
    min_depth_m: float = 0.0
    max_depth_m: float = float("inf")
    #: session -> (3, tags + 2) counts: pixels, failures, bad-2 pixels
    sessions: dict[str, np.ndarray] = field(init=False, default_factory=dict)

    @property
    def _k(self) -> int:
        return len(self.names) + 2  # every tag, untagged, untagged & textured

    def _total(self, row: int) -> np.ndarray:
        out = np.zeros(self._k, np.int64)
        for c in self.sessions.values():
            out += c[row]
        return out

    @property
    def n(self) -> np.ndarray:
        return self._total(0)

    @property
    def fail(self) -> np.ndarray:
        return self._total(1)

    @property
    def bad(self) -> np.ndarray:
        return self._total(2)

    def add(self, est_depth: np.ndarray, gt_depth: np.ndarray, tags: np.ndarray,
            fx_baseline: float, textured: np.ndarray | None = None, border_px: int = 0,
            session: str = "") -> None:
        """One frame of ``session``: estimated and ground-truth depth (m, NaN/inf/<=0 =
        none), tag bits.

        Pixels whose true match lies outside the right image, and the `border_px` leftmost
        columns a matcher cannot search by construction (SGBM's disparity range), are
        not evaluated: no tag and no texture could change them.
        """
        if est_depth.shape != gt_depth.shape or tags.shape != gt_depth.shape:
            raise ValueError(f"shape mismatch: estimate {est_depth.shape}, ground truth "
                             f"{gt_depth.shape}, tags {tags.shape}")
        gt_ok = np.isfinite(gt_depth) & (gt_depth > 0)
        in_range = gt_ok & (gt_depth >= self.min_depth_m) & (gt_depth <= self.max_depth_m)
        cols = np.arange(gt_depth.shape[1], dtype=np.float32)[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            in_view = cols - fx_baseline / np.where(gt_ok, gt_depth, np.inf) >= 0
        in_range &= in_view & (cols >= border_px)
        est_ok = np.isfinite(est_depth) & (est_depth > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            derr = np.abs(est_depth - gt_depth)
            disp_err = np.abs(fx_baseline / est_depth - fx_baseline / gt_depth)
        failed = ~est_ok | (derr > self.failure_threshold_m)
        bad = ~est_ok | (disp_err > self.bad_px)
        tags = tags.astype(np.int64)
        masks = [((tags >> b) & 1).astype(bool) for b in range(len(self.names))]
        masks.append(tags == 0)
        masks.append((tags == 0) & (textured if textured is not None else True))
        c = self.sessions.setdefault(session, np.zeros((3, self._k), np.int64))
        for i, m in enumerate(masks):
            sel = m & in_range
            c[0, i] += int(sel.sum())
            c[1, i] += int((failed & sel).sum())
            c[2, i] += int((bad & sel).sum())

    def absorb(self, other: PixelEffects) -> None:
        """Add another accumulator's sessions (same tags): the pooled ``all`` rows."""
        if other.names != self.names:
            raise ValueError(f"cannot pool tags {other.names} into {self.names}")
        for name, c in other.sessions.items():
            self.sessions.setdefault(name, np.zeros((3, self._k), np.int64))
            self.sessions[name] += c

    def table(self, perception: str, split: str) -> pd.DataFrame:
        """Rows for every tag seen (failure_rate and bad_2) against the untagged pixels of
        the same sessions (only sessions with both count in a row; none: ratio NaN, and
        ``error_untagged`` NaN says why), plus the untagged-textured reference."""
        u = len(self.names)
        rows = []
        for name, i in zip([*self.names, UNTAGGED_TEXTURED], [*range(u), u + 1], strict=True):
            have = [c for c in self.sessions.values() if c[0, i] > 0]
            if not have:
                continue
            both = [c for c in have if c[0, u] > 0]
            use = np.sum(both if both else have, axis=0)
            n_in, n_un = int(use[0, i]), int(use[0, u]) if both else 0
            for metric, r in (("failure_rate", 1), ("bad_2", 2)):
                un = use[r, u] / n_un if n_un else np.nan
                rows.append(_row(name, perception, split, metric, use[r, i] / n_in, un,
                                 n_in, n_un))
        return pd.DataFrame(rows, columns=COLUMNS)


def effects_table(by_split: dict[str, PixelEffects], perception: str) -> pd.DataFrame:
    """Rows of every split, plus pooled ``all`` rows when there are several splits (each
    tag against the untagged pixels of its own sessions, pooled over the sessions that have
    both)."""
    tables = [eff.table(perception, split) for split, eff in by_split.items()]
    if len(by_split) > 1:
        first = next(iter(by_split.values()))
        pooled = PixelEffects(first.names, first.failure_threshold_m, first.bad_px,
                              first.min_depth_m, first.max_depth_m)
        for split, eff in by_split.items():
            for name, c in eff.sessions.items():  # a session named in two splits stays two
                pooled.sessions[f"{split}:{name}"] = c.copy()
        tables.append(pooled.table(perception, "all"))
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=COLUMNS)


def tag_shares(tags: np.ndarray | None, n: int) -> np.ndarray:
    """Share of a frame's pixels under each of `n` tag bits."""
    if tags is None or n == 0:
        return np.zeros(n)
    t = tags.astype(np.int64)
    return np.array([((t >> b) & 1).mean() for b in range(n)])


def _row(tag: str, perception: str, split: str, metric: str, inside: float, untagged: float,
         n_in: int, n_un: int) -> dict[str, object]:
    ratio = inside / untagged if untagged and np.isfinite(untagged) and untagged > 0 else np.nan
    return {"tag": tag, "perception": perception, "split": split, "metric": metric,
            "error_in_tag": float(inside), "error_untagged": float(untagged),
            "ratio": float(ratio), "support_in_tag": n_in, "support_untagged": n_un}


def feature_effects(errors: np.ndarray, tags: np.ndarray, names: list[str], perception: str,
                    split: str, sessions: np.ndarray | None = None) -> pd.DataFrame:
    """Mean reprojection error of features inside each tag vs untagged features of the
    same sessions (``sessions`` (N,), one id per feature; None: one session).

    `errors` (N,) in pixels, `tags` (N,) the tag bits under each feature's keypoint. A tag
    is compared over the sessions that have both tagged and untagged features; with none,
    its ratio is NaN (not measurable).
    """
    errors = np.asarray(errors, float)
    tags = np.asarray(tags).astype(np.int64)
    sess = np.zeros(len(errors), int) if sessions is None else np.asarray(sessions)
    ok = np.isfinite(errors)
    errors, tags, sess = errors[ok], tags[ok], sess[ok]
    un = tags == 0
    rows = []
    for b, name in enumerate(names):
        m = ((tags >> b) & 1).astype(bool)
        if not m.any():
            continue
        both = np.isin(sess, np.intersect1d(sess[m], sess[un]))
        m_in = m & both if both.any() else m
        u_in = un & both
        e_un = float(errors[u_in].mean()) if u_in.any() else np.nan
        rows.append(_row(name, perception, split, "reproj_err_px", float(errors[m_in].mean()),
                         e_un, int(m_in.sum()), int(u_in.sum())))
    return pd.DataFrame(rows, columns=COLUMNS)


def dominant_tag(tag_fractions: np.ndarray, names: list[str], min_share: float = 0.2) -> str:
    """The tag covering the largest share of a frame, or UNTAGGED below `min_share`."""
    if not len(names) or not np.size(tag_fractions):
        return UNTAGGED
    k = int(np.argmax(tag_fractions))
    return names[k] if tag_fractions[k] >= min_share else UNTAGGED


def precursor_shares(loss_frames: list[int], frame_tag_fractions: np.ndarray,
                     window: int = 3) -> np.ndarray:
    """(losses, tags): mean tag shares over the `window` frames before each loss.

    `frame_tag_fractions` (frames, tags): share of each frame's pixels under each tag.
    """
    out = []
    for f in loss_frames:
        lo = max(0, int(f) - window)
        fr = frame_tag_fractions[lo:max(lo + 1, int(f))]
        out.append(fr.mean(axis=0) if len(fr) else np.zeros(frame_tag_fractions.shape[1]))
    return np.asarray(out, float).reshape(len(loss_frames), frame_tag_fractions.shape[1])


def loss_precursors(shares: np.ndarray, names: list[str], perception: str, split: str,
                    min_share: float = 0.2) -> pd.DataFrame:
    """Share of tracking losses whose preceding frames a tag dominates.

    `shares` (losses, tags) from `precursor_shares`. The untagged column is the share of
    losses dominated by no tag.
    """
    n = len(shares)
    dom = [dominant_tag(sh, names, min_share) for sh in shares]
    share_un = dom.count(UNTAGGED) / n if n else np.nan
    rows = []
    for name in names:
        c = dom.count(name)
        if c:
            rows.append(_row(name, perception, split, "loss_share", c / n, share_un, c,
                             dom.count(UNTAGGED)))
    return pd.DataFrame(rows, columns=COLUMNS)


def merge_into(results_dir: Path, df: pd.DataFrame, perceptions: list[str]) -> pd.DataFrame:
    """Replace the rows of `perceptions` in results_dir/hard_case_effects.csv by `df`.

    Each experiment measures its own perception functions; the table gathers all of them.
    """
    path = Path(results_dir) / "hard_case_effects.csv"
    old = pd.read_csv(path) if path.is_file() else pd.DataFrame(columns=COLUMNS)
    old = old[~old["perception"].isin(perceptions)]
    parts = [d for d in (old, df) if len(d)]
    out = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=COLUMNS)
    return out.sort_values(["perception", "split", "metric", "tag"], kind="stable",
                           ignore_index=True)


def tag_names(meta: dict) -> list[str]:
    """Tag names by bit index from a session's meta.json legend ([] without tags)."""
    legend = {int(k): str(v) for k, v in (meta.get("tag_legend") or {}).items()}
    return [legend.get(b, f"tag{b}") for b in range(max(legend) + 1)] if legend else []


def write_effects(results_dir: Path, df: pd.DataFrame, perceptions: list[str]) -> list[Path]:
    """Merge `df` into hard_case_effects.csv / .md and return the written paths."""
    from ipr_exp.report.tables import write_table

    merged = merge_into(results_dir, df, perceptions)
    path = write_table(merged, Path(results_dir), "hard_case_effects", floatfmt=".4f")
    return [path, path.with_suffix(".md")]


#: a hard case "hurts" when it at least doubles a perception function's error
HURT_RATIO = 2.0
NOT_MEASURABLE = "not measurable: no untagged reference in the same session"
_PRIMARY = {"failure_rate", "bad_2", "reproj_err_px"}


def verdicts(df: pd.DataFrame) -> pd.DataFrame:
    """Per (perception, tag): the largest error ratio over splits and primary metrics, and
    whether the hard case hurts (ratio >= HURT_RATIO), is cosmetic for that function, or
    is not measurable (no session has both the tag and untagged pixels or features: a
    frame-wide condition such as night, whose effect only another session could show,
    under other conditions too)."""
    d = df[df["metric"].isin(_PRIMARY) & (df["tag"] != UNTAGGED_TEXTURED)]
    if not len(d):
        return pd.DataFrame(columns=["perception", "tag", "max_ratio", "metric", "verdict"])
    d = d.assign(r=d["ratio"].fillna(-1.0))
    best = d.loc[d.groupby(["perception", "tag"], sort=True)["r"].idxmax()]
    out = best[["perception", "tag", "ratio", "metric", "split"]].rename(
        columns={"ratio": "max_ratio"})
    out["verdict"] = np.where(out["max_ratio"].isna(), NOT_MEASURABLE,
                              np.where(out["max_ratio"] >= HURT_RATIO, "hurts", "cosmetic"))
    return out.reset_index(drop=True)
