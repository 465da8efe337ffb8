"""How much IV-SLAM's cost map moves the Huber thresholds at all: with costs near 0 every
threshold is ORB-SLAM's theta_max, and the two methods' rows differ by run-to-run noise."""

from __future__ import annotations

import numpy as np

#: a feature whose predicted cost is over this has its Huber threshold at 0.82 theta_max or
#: less (theta_max (1 - c) / (1 + c) at c = 0.1)
COST_SIGNAL_LEVEL = 0.1
#: a cost map that moves fewer features than this over COST_SIGNAL_LEVEL leaves
#: IV-SLAM ~ ORB-SLAM
MIN_COST_SIGNAL = 0.01


def cost_summary(costs: np.ndarray) -> dict[str, float]:
    """Mean predicted cost of the ranked features and the share over COST_SIGNAL_LEVEL."""
    n = len(costs)
    return {"ivslam_mean_feature_cost": float(costs.mean()) if n else float("nan"),
            f"ivslam_frac_cost_over_{COST_SIGNAL_LEVEL}":
                float((costs > COST_SIGNAL_LEVEL).mean()) if n else float("nan")}


def cost_signal_reasons(costs: np.ndarray) -> list[str]:
    """Why the IV-SLAM rows cannot differ from ORB-SLAM's (empty: the cost map matters)."""
    if not len(costs):
        return ["ORB-SLAM tracked no test feature, so there was nothing for the cost map to "
                "weigh"]
    frac = float((costs > COST_SIGNAL_LEVEL).mean()) if len(costs) else 0.0
    if frac >= MIN_COST_SIGNAL:
        return []
    return [f"the cost-map net predicts a cost over {COST_SIGNAL_LEVEL} for {100 * frac:.1f}% "
            "of the test features, so IV-SLAM's Huber thresholds are ORB-SLAM's almost "
            "everywhere and the rows differ by run-to-run noise only"]
