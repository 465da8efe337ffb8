"""Choose ACI's step (``stereo_uncertainty.conformal.aci_gamma``) on held-out sessions only.

The conformal calibration sessions (held out of every fit, never a test session) hold a
shift of their own: day and night sessions. Calibrate on one half (even sessions: day,
odd: night), run ACI along the other half in sequence order, and report the long-run
coverage at every level for each candidate step; the rule (fixed before reading any test
result under it): the smallest step whose coverage is within ``--within`` of every level
in both directions. The constant-width interval (F's own error, no introspection) is
scored, so the choice does not favour any method. Usage, after a run's perceive stage:

    .venv/bin/python scripts/aci_gamma_on_calibration.py \
        [intermediate/default/stereo_uncertainty/perceive/conformal.npz]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ipr_exp.evaluation.conformal import (
    FrameScores,
    RiskControlQuantile,
    adaptive_conformal,
    split_conformal,
)

GAMMAS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
LEVELS = (0.8, 0.9, 0.95)
MAX_DEPTH_M = 20.0  # the failure tables' range (conf/evaluation/failure_prediction.yaml)


def _frames(data: dict, idx: list[int]) -> tuple[list[FrameScores], list[np.ndarray]]:
    frames, sigmas = [], []
    for j in idx:
        gt, est = data["depth"][j], data["f_depth"][j]
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(gt) & (gt > 0) & (gt <= MAX_DEPTH_M) & np.isfinite(est)
        frames.append(FrameScores.of(est, np.ones_like(gt), gt, ok))
        sigmas.append(np.ones(int(ok.sum())))
    return frames, sigmas


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz", nargs="?", type=Path, default=Path(
        "intermediate/default/stereo_uncertainty/perceive/conformal.npz"))
    ap.add_argument("--within", type=float, default=0.003)
    args = ap.parse_args()
    with np.load(args.npz) as z:
        data = {k: z[k] for k in ("depth", "f_depth", "name")}
    session = [int(str(n).rsplit("/", 1)[0][-3:]) for n in data["name"]]
    halves = {p: [i for i, s in enumerate(session) if s % 2 == p] for p in (0, 1)}
    worst = dict.fromkeys(GAMMAS, 0.0)
    print("calibrate -> stream | level | split | " + " | ".join(f"g={g}" for g in GAMMAS))
    for cal, stream, name in ((0, 1, "even -> odd"), (1, 0, "odd -> even")):
        quantile = RiskControlQuantile(_frames(data, halves[cal])[0])
        frames, sigmas = _frames(data, halves[stream])
        for level in LEVELS:
            alpha = 1.0 - level
            row = [split_conformal(frames, sigmas, quantile, alpha).coverage]
            for g in GAMMAS:
                cov = adaptive_conformal(frames, sigmas, quantile, alpha, g)[0].coverage
                worst[g] = max(worst[g], abs(cov - level))
                row.append(cov)
            print(f"{name} | {level:.2f} | " + " | ".join(f"{v:.3f}" for v in row))
    print("worst |coverage - level|: " + ", ".join(f"g={g}: {w:.4f}" for g, w in worst.items()))
    chosen = next((g for g in GAMMAS if worst[g] <= args.within), None)
    print(f"chosen (smallest within {args.within}): {chosen}")


if __name__ == "__main__":
    main()
