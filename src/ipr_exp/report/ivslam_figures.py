"""Figures of the IV-SLAM experiment (headless matplotlib)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ipr_exp.report.figure_io import save_figure  # noqa: E402

COLORS = {"ORB-SLAM": "tab:blue", "IV-SLAM": "tab:orange",
          "IV-SLAM (oracle cost)": "tab:green", "IV-SLAM (pose oracle)": "tab:purple"}


def per_trajectory_bars(per: pd.DataFrame, path: Path) -> Path:
    """Failures, translation and rotation error per trajectory, one bar per method."""
    keys = [("failures", "failures"), ("trans_err_pct", "translation error (%)"),
            ("rot_err_deg_per_m", "rotation error (deg/m)")]
    trajs = list(dict.fromkeys(per["dataset"] + "/" + per["trajectory"]))
    fig, axes = plt.subplots(3, 1, figsize=(max(6, 1.2 * len(trajs)), 8), squeeze=False)
    x = np.arange(len(trajs))
    methods = [m for m in COLORS if m in set(per["method"])]
    w = 0.8 / max(len(methods), 1)
    for ax, (col, title) in zip(axes[:, 0], keys, strict=True):
        for k, method in enumerate(methods):
            sub = per[per["method"] == method]
            lab = list(sub["dataset"] + "/" + sub["trajectory"])
            vals = [float(sub[col].iloc[lab.index(t)]) if t in lab else np.nan for t in trajs]
            ax.bar(x + (k - (len(methods) - 1) / 2) * w, np.nan_to_num(vals), w,
                   label=method, color=COLORS[method])
        ax.set_ylabel(title)
        ax.set_xticks(x, trajs, rotation=20, fontsize=8)
    axes[0, 0].legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def _pick(per: pd.DataFrame) -> tuple[str, str] | None:
    """The trajectory where the methods differ most (failures first, then error)."""
    if per.empty:
        return None
    # no sub-trajectory long enough: errors are NaN, which pivot_table would drop
    filled = per.fillna({"failures": 0.0, "trans_err_pct": 0.0})
    piv = filled.pivot_table(index=["dataset", "trajectory"], columns="method",
                             values=["failures", "trans_err_pct"], aggfunc="first")
    score = (piv["failures"].diff(axis=1).abs().iloc[:, -1].fillna(0) * 100
             + piv["trans_err_pct"].diff(axis=1).abs().iloc[:, -1].fillna(0))
    return tuple(score.idxmax())  # type: ignore[return-value]


def trajectories(per: pd.DataFrame, runs: dict, seqs: dict, path: Path) -> Path | None:
    """Top view (x-z) of the reference and both methods' sub-trajectories."""
    key = _pick(per)
    if key is None:
        return None
    seq = seqs[key]
    fig, ax = plt.subplots(figsize=(6, 6))
    gt = seq.poses[:, :3, 3]
    ax.plot(gt[:, 0], gt[:, 2], "k-", lw=2, label="reference (ground truth)")
    for method, color in COLORS.items():
        slam = runs.get((*key, method))
        if slam is None:
            continue
        for k, st in enumerate(slam.subtrajectories):
            # each map has its own frame: anchor it at the reference pose of its first frame
            est = np.stack(st.poses)
            anchored = seq.poses[st.frames[0]] @ np.linalg.inv(est[0]) @ est
            p = anchored[:, :3, 3]
            ax.plot(p[:, 0], p[:, 2], "-", color=color, lw=1.2,
                    label=method if k == 0 else None)
        for f in slam.failures:
            ax.plot(gt[f, 0], gt[f, 2], "x", color=color, ms=9)
    ax.set_title(f"{key[0]}/{key[1]}\n(x = tracking failure; each sub-trajectory anchored "
                 "at its first reference pose)", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.axis("equal")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def feature_snapshot(runs: dict, seqs: dict, path: Path) -> Path | None:
    """One IV-SLAM frame: features the cost map calls reliable (green) or not (red)."""
    best = None
    for (dataset, traj, method), slam in runs.items():
        if method != "IV-SLAM":
            continue
        for fl in slam.logs:
            if fl.event == "tracked" and len(fl.cost):
                score = float(np.std(fl.cost)) * len(fl.cost)
                if best is None or score > best[0]:
                    best = (score, dataset, traj, fl, slam.last_costmap)
    if best is None:
        return None
    _, dataset, traj, fl, _ = best
    frame = seqs[(dataset, traj)][fl.index]
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.imshow(frame.left)
    bad = fl.cost >= 0.5
    ax.scatter(fl.uv[~bad, 0], fl.uv[~bad, 1], s=10, c="lime", label="reliable")
    ax.scatter(fl.uv[bad, 0], fl.uv[bad, 1], s=10, c="red", label="unreliable")
    ax.set_title(f"{dataset}/{traj} frame {fl.index}: predicted reliability")
    ax.legend(loc="lower right")
    ax.axis("off")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def ranking_curve(rank: pd.DataFrame, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for col, style in (("random", "k--"), ("introspection", "C1-o"), ("ideal", "C2-"),
                       ("frame_oracle", "C0:"), ("label_oracle", "C4-."),
                       ("tag_oracle", "C5--")):
        if len(rank) and col in rank:
            ax.plot(rank["top_pct"], rank[col], style, label=col)
    ax.set_xlabel("top x% of features")
    ax.set_ylabel("mean GT reprojection error (px)")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path


def paired_differences(agg: pd.DataFrame, path: Path) -> Path | None:
    """Each IV-SLAM variant minus ORB-SLAM per dataset, with its 95 % paired bootstrap
    interval over the repeats: an interval crossing the dashed zero line is no result."""
    panels = [("trans_err", "translation error diff (% points)"),
              ("rot_err", "rotation error diff (deg/m)"), ("failures", "failures diff"),
              ("mdbf", "MDBF diff (m)")]
    rows = agg[agg["method"] != "ORB-SLAM"].dropna(subset=["trans_err_diff"])
    if rows.empty:
        return None
    labels = list(rows["dataset"] + ": " + rows["method"])
    fig, axes = plt.subplots(1, 4, figsize=(14, 1.2 + 0.5 * len(rows)), sharey=True)
    y = np.arange(len(rows))
    for ax, (name, title) in zip(axes, panels, strict=True):
        mid = rows[f"{name}_diff"].to_numpy(float)
        lo = rows[f"{name}_diff_ci_low"].to_numpy(float)
        hi = rows[f"{name}_diff_ci_high"].to_numpy(float)
        colors = [COLORS.get(m, "k") for m in rows["method"]]
        for k in range(len(rows)):
            ax.errorbar(mid[k], y[k], xerr=[[max(mid[k] - lo[k], 0)], [max(hi[k] - mid[k], 0)]],
                        fmt="o", color=colors[k], capsize=3)
        ax.axvline(0.0, color="k", ls="--", lw=0.8)
        ax.set_title(title, fontsize=9)
    axes[0].set_yticks(y, labels, fontsize=8)
    fig.suptitle(f"paired difference to ORB-SLAM, {int(rows['repeats'].max())} repeats",
                 fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return path
