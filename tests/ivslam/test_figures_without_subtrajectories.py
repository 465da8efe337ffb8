"""The figures survive runs where no sub-trajectory was long enough to score (NaN errors)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ipr_exp.report.ivslam_figures import _pick, per_trajectory_bars


def test_pick_and_bars_with_nan_errors(tmp_path):
    per = pd.DataFrame([
        {"method": m, "dataset": "easy", "trajectory": t, "failures": f,
         "trans_err_pct": np.nan, "rot_err_deg_per_m": np.nan}
        for m in ("ORB-SLAM", "IV-SLAM") for t, f in (("a", 0), ("b", 1 if m == "IV-SLAM"
                                                                   else 3))])
    assert _pick(per) == ("easy", "b")  # the methods differ in failures there
    assert per_trajectory_bars(per, tmp_path / "bars.png").is_file()
