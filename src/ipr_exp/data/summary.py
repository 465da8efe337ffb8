"""Per-session statistics of a dataset: what each split holds, and how hard it is."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ipr_exp.data.sequence import Sequence

_MAX_SAMPLED_FRAMES = 20


def _sampled(seq: Sequence) -> list[int]:
    n = len(seq)
    return sorted(set(np.linspace(0, n - 1, min(n, _MAX_SAMPLED_FRAMES)).astype(int).tolist()))


def trajectory_stats(poses: np.ndarray, times: np.ndarray) -> dict[str, float]:
    """Distance, duration, speed and yaw-rate statistics (fast turns lose SLAM)."""
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    dt = np.diff(times)
    rel = np.einsum("nji,njk->nik", poses[:-1, :3, :3], poses[1:, :3, :3])
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    rate = np.degrees(angle / np.maximum(dt, 1e-9)) if len(dt) else np.zeros(1)
    speed = steps / np.maximum(dt, 1e-9) if len(dt) else np.zeros(1)
    return {
        "distance_m": float(steps.sum()),
        "duration_s": float(times[-1] - times[0]) if len(times) > 1 else 0.0,
        "mean_speed_mps": float(speed.mean()) if speed.size else 0.0,
        "max_speed_mps": float(speed.max()) if speed.size else 0.0,
        "p95_turn_deg_s": float(np.percentile(rate, 95)) if rate.size else 0.0,
        "max_turn_deg_s": float(rate.max()) if rate.size else 0.0,
    }


def session_summary(seq: Sequence, split: str) -> dict[str, object]:
    """One row: trajectory, depth coverage, supervisory error and hard-case pixel shares."""
    row: dict[str, object] = {
        "split": split,
        "environment": seq.environment,
        "session": seq.name,
        "weather": seq.meta.get("weather", ""),
        "fast_turns": bool(seq.meta.get("fast_turns", False)),
        "frames": len(seq),
    }
    if seq.poses is not None and seq.times is not None and len(seq) > 1:
        row.update(trajectory_stats(seq.poses, seq.times))
    legend = {int(k): v for k, v in seq.meta.get("tag_legend", {}).items()}
    tag_pixels = dict.fromkeys(legend.values(), 0)
    depth_valid, sup_valid, sup_err, total = 0, 0, [], 0
    for i in _sampled(seq):
        frame = seq[i]
        total += frame.left.shape[0] * frame.left.shape[1]
        if frame.depth is not None:
            depth_valid += int(np.isfinite(frame.depth).sum())
        if frame.supervisory is not None:
            valid = np.isfinite(frame.supervisory)
            sup_valid += int(valid.sum())
            if frame.depth is not None:
                both = valid & np.isfinite(frame.depth)
                sup_err.append(np.abs(frame.supervisory[both] - frame.depth[both]))
        if frame.tags is not None:
            for bit, name in legend.items():
                tag_pixels[name] += int(((frame.tags >> bit) & 1).sum())
    total = max(total, 1)
    if seq.has_depth:
        row["depth_valid_frac"] = depth_valid / total
    if seq.has_supervisory:
        row["supervisory_valid_frac"] = sup_valid / total
        errs = np.concatenate(sup_err) if sup_err else np.zeros(0)
        row["supervisory_mae_m"] = float(errs.mean()) if errs.size else float("nan")
    for name, count in tag_pixels.items():
        row[f"tag_{name}"] = count / total
    return row


def dataset_summary(splits: dict[str, list[Sequence]]) -> pd.DataFrame:
    rows = [session_summary(seq, split) for split, seqs in splits.items() for seq in seqs]
    return pd.DataFrame(rows)


def dataset_metrics(summary: pd.DataFrame) -> dict[str, float]:
    """Split-level totals for MLflow and DVC metrics."""
    out: dict[str, float] = {}
    for split, rows in summary.groupby("split"):
        out[f"{split}_sessions"] = float(len(rows))
        out[f"{split}_frames"] = float(rows["frames"].sum())
        if "distance_m" in rows:
            out[f"{split}_distance_m"] = float(rows["distance_m"].sum())
        if "supervisory_mae_m" in rows:
            out[f"{split}_supervisory_mae_m"] = float(rows["supervisory_mae_m"].mean())
    return out
