"""How well the learned cost finds the edges the pose oracle distrusts.

The pose oracle's run logs each final-round edge with its oracle cost (its chi2 at the
reference's motion, normalised as the labels are); the learned cost at the same features'
pixels is what the introspection function would have said. The share of the oracle's SLAM
gain a learned cost can take is bounded by how well it ranks these edges, so the table
sits beside ``slam_aggregate``: AUROC for the edges the oracle costs >= ``HIGH_COST`` and
Spearman's rho over all of them (0.5 = a guess, 1 = the oracle's order).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import spearmanr
from sklearn.metrics import roc_auc_score

#: an edge the oracle calls bad: its chi2 at the true motion halfway from the 3-dof median
#: to the 99 % quantile or beyond
HIGH_COST = 0.5
COLUMNS = ["dataset", "edges", "oracle_mean", "oracle_high_share", "learned_mean",
           "learned_auroc", "learned_spearman"]


def recognition_row(dataset: str, oracle: np.ndarray, learned: np.ndarray) -> dict:
    """One dataset's row; AUROC and rho are NaN where they are undefined (one class, or a
    constant cost)."""
    o = np.asarray(oracle, float)
    c = np.asarray(learned, float)
    ok = np.isfinite(o) & np.isfinite(c)
    o, c = o[ok], c[ok]
    hi = o >= HIGH_COST
    auroc = float(roc_auc_score(hi, c)) if 0 < hi.sum() < len(hi) else float("nan")
    rho = (float(spearmanr(c, o).statistic) if len(o) > 2 and np.ptp(c) > 0 and np.ptp(o) > 0
           else float("nan"))
    return {"dataset": dataset, "edges": int(len(o)),
            "oracle_mean": float(o.mean()) if len(o) else float("nan"),
            "oracle_high_share": float(hi.mean()) if len(o) else float("nan"),
            "learned_mean": float(c.mean()) if len(c) else float("nan"),
            "learned_auroc": auroc, "learned_spearman": rho}


def recognition_table(pairs: dict[str, list[tuple[np.ndarray, np.ndarray]]]) -> pd.DataFrame:
    """Rows per dataset from (oracle cost, learned cost) arrays of each of its sessions."""
    rows = [recognition_row(d, np.concatenate([p[0] for p in ps]),
                            np.concatenate([p[1] for p in ps]))
            for d, ps in pairs.items() if ps]
    return pd.DataFrame(rows, columns=COLUMNS)
