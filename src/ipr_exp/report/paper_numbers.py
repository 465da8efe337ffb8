"""The paper's own numbers (REFERENCE.md section 2), for the report to show beside ours."""

from __future__ import annotations

import pandas as pd

_FP_COLS = ["method", "precision", "recall", "f1", "nll"]

FAILURE_PREDICTION_ID = pd.DataFrame(
    [
        ["IPr", 0.6333, 0.8704, 0.6874, -0.8717],
        ["Ensemble", 0.6642, 0.8525, 0.7197, -0.8182],
        ["Ensemble-Uncalib", 0.8553, 0.5721, 0.6156, -0.6191],
        ["MCDropout", 0.5897, 0.7998, 0.6259, -0.7853],
        ["MCDropout-Uncalib", 0.9875, 0.5000, 0.4937, -0.6192],
    ],
    columns=_FP_COLS,
)

FAILURE_PREDICTION_OOD = pd.DataFrame(
    [
        ["IPr", 0.6162, 0.8157, 0.6521, -0.8056],
        ["IPr-Ensemble", 0.6091, 0.8310, 0.6404, -0.8083],
        ["Ensemble", 0.6730, 0.8271, 0.7203, -0.7696],
        ["Ensemble-Uncalib", 0.9704, 0.5000, 0.4879, -0.5286],
        ["MCDropout", 0.6312, 0.8121, 0.6724, -0.7496],
        ["MCDropout-Uncalib", 0.9763, 0.5000, 0.4879, -0.5285],
    ],
    columns=_FP_COLS,
)

COMPUTE_COST = pd.DataFrame(
    [
        ["IPr", "GPU", 16.70, 16.97],
        ["Ensemble", "GPU", 244.85, 222.0],
        ["MCDropout", "GPU", 244.80, 222.0],
    ],
    columns=["method", "device", "time_ms", "memory_mb"],
)

SLAM_AGGREGATE = pd.DataFrame(
    [
        ["IV-SLAM", "real robot", 2.0, 5.85, 0.511, 621.1],
        ["ORB-SLAM", "real robot", 2.0, 9.20, 0.555, 357.1],
        ["IV-SLAM", "simulation", 20.0, 12.25, 0.172, 450.4],
        ["ORB-SLAM", "simulation", 20.0, 18.20, 0.197, 312.7],
    ],
    columns=["method", "dataset", "delta_m", "trans_err_pct", "rot_err_deg_per_m", "mdbf_m"],
)

#: result stem -> the paper's table for it (stems without an entry have no paper numbers)
PAPER_TABLES: dict[str, pd.DataFrame] = {
    "failure_prediction_id": FAILURE_PREDICTION_ID,
    "failure_prediction_ood": FAILURE_PREDICTION_OOD,
    "compute_cost": COMPUTE_COST,
    "slam_aggregate": SLAM_AGGREGATE,
}

PAPER_NOTES: dict[str, str] = {
    "failure_prediction_id": "Macro averages over {failure, no failure}, zero_division=1; "
    "failure = |depth error| > 1 m; AirSim City test set.",
    "failure_prediction_ood": "As above, on the held-out Neighborhood environment.",
    "compute_cost": "Extra cost of uncertainty estimation on top of perception, per frame, GPU; "
    "compare with our time_ms / memory_mb (the extra cost; total_* adds F's own pass).",
    "slam_aggregate": "RPE over segments delta_m apart; MDBF = distance / failures. KITTI: "
    "0.77% vs 0.77%; EuRoC: 4.74% vs 5.64% translation error (IV-SLAM vs ORB-SLAM).",
}
