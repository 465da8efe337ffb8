"""The learned stereo net's training, drawn: validation EPE and bad-2 per epoch."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ipr_exp.report.figure_io import save_figure  # noqa: E402


def learning_curve_figure(curves: dict[str, list[dict[str, float]]], path: str,
                          val_sessions: list[str]) -> None:
    """One line per Ensemble member (member 0 is F), EPE and bad-2 side by side."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for member, rows in curves.items():
        if not rows:
            continue
        ep = [r["epoch"] + 1 for r in rows]
        axes[0].plot(ep, [r["val_epe_px"] for r in rows], marker="o", ms=3, label=member)
        axes[1].plot(ep, [100 * r["val_bad_2"] for r in rows], marker="o", ms=3,
                     label=member)
    axes[0].set_ylabel("validation EPE (px)")
    axes[1].set_ylabel("validation bad-2 (%)")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    fig.suptitle("GA-Net-like F, held-out training session(s): " + ", ".join(val_sessions),
                 fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
