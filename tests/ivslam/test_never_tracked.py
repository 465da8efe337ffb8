"""A session on which SLAM never tracks a frame (all-black images) is a state of its own:
frames tracked 0, failures and MDBF undefined (not 0, which would read as a perfect run),
and the report names the images as the cause, not the cost-map net."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.street_scene import write_street_session
from ipr_exp.evaluation import slam_runs
from ipr_exp.experiments.ivslam import never_tracked_notes, slam_aggregate
from ipr_exp.perception.vslam import SlamSettings
from ipr_exp.report.degenerate import degenerate_notes, record_degenerate
from ipr_exp.report.slam_verdicts import slam_verdicts
from ipr_exp.report.tables import write_table

SETTINGS = SlamSettings(n_features=400, n_levels=3, fast_threshold=6, min_matches=6,
                        min_tracked=8, failure_keyframes=0)


class _Black:
    """A session whose cameras see nothing (lens caps on): every image all zeros."""

    def __init__(self, seq: Any) -> None:
        self._seq = seq

    def __len__(self) -> int:
        return len(self._seq)

    def __getitem__(self, i: int) -> Any:
        fr = self._seq[i]
        return replace(fr, left=np.zeros_like(fr.left), right=np.zeros_like(fr.right))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._seq, name)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[slam_runs.SlamRun]:
    root = tmp_path_factory.mktemp("street")
    seq = load_sequence(write_street_session(root / "s000", 10, 160, 120, seed=3))
    out = []
    for name, s in (("lit", seq), ("black", _Black(seq))):
        for r in range(2):
            job = slam_runs.SessionJob(order=r, dataset="challenging", trajectory=name,
                                       seq=s, perturbation=slam_runs.Perturbation.of_repeat(
                                           r, 1, 0.0, seed=0), settings=SETTINGS,
                                       delta_m=2.0)
            out += slam_runs.run_job(job)
    return out


def _per(runs: list[slam_runs.SlamRun]) -> pd.DataFrame:
    """The evaluate stage's per-trajectory rows, twice over: as ORB-SLAM and as IV-SLAM."""
    rows = []
    for method in ("ORB-SLAM", "IV-SLAM"):
        rows += [{"method": method, "dataset": r.dataset, "trajectory": r.trajectory,
                  "repeat": r.repeat, **r.metrics, "frames": 10 - r.repeat,
                  "frames_tracked": r.frames_tracked} for r in runs]
    return pd.DataFrame(rows)


def test_black_images_are_never_tracked_and_count_no_failures(runs) -> None:
    black = [r for r in runs if r.trajectory == "black"]
    lit = [r for r in runs if r.trajectory == "lit"]
    assert black and all(r.frames_tracked == 0 for r in black)
    assert all(np.isnan(r.metrics["failures"]) and np.isnan(r.metrics["distance_m"])
               for r in black)
    assert all(r.frames_tracked > 5 and r.metrics["failures"] == len(r.failures) for r in lit)
    assert all(r.metrics["distance_m"] > 0 for r in lit)


def test_the_aggregate_marks_failures_and_mdbf_undefined(runs) -> None:
    agg = slam_aggregate(_per(runs), 2.0, 200, 0)
    for _, row in agg.iterrows():
        assert row["never_tracked"] == 2  # the black session's two repeats
        assert np.isnan(row["failures"]) and np.isnan(row["mdbf_m"])
        assert np.isfinite(row["trans_err_pct"])  # over the runs that tracked
    iv = agg[agg["method"] == "IV-SLAM"].iloc[0]
    assert np.isnan(iv["failures_diff"]) and np.isnan(iv["failures_diff_ci_low"])
    assert np.isnan(iv["mdbf_diff_ci_high"])
    lit_only = slam_aggregate(_per([r for r in runs if r.trajectory == "lit"]), 2.0, 200, 0)
    assert (lit_only["never_tracked"] == 0).all() and np.isfinite(lit_only["failures"]).all()
    assert (lit_only["mdbf_m"] > 0).all()
    assert np.isfinite(lit_only["failures_diff"].iloc[1])


def test_the_report_names_the_images_not_the_cost_map(runs, tmp_path: Path) -> None:
    agg = slam_aggregate(_per(runs), 2.0, 200, 0)
    write_table(agg, tmp_path, "slam_aggregate")
    notes = never_tracked_notes(agg)
    record_degenerate(tmp_path, "slam_aggregate", notes)
    assert len(notes) == 2 and all("never tracked a frame in 2" in n and
                                   "not the cause" in n for n in notes)
    text = " ".join(degenerate_notes(tmp_path))
    assert "changed no Huber threshold" not in text
    verdicts = " ".join(slam_verdicts(agg))
    assert "failures per pass nan [nan, nan]: undefined" in verdicts
