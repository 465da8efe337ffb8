"""IV-SLAM rows are marked when the cost map moves no threshold, keeping the train note."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ipr_exp.experiments.ivslam import UNTRAINED_NOTE, _record_cost_signal
from ipr_exp.report.degenerate import record_degenerate, recorded_degenerate


def test_flat_cost_map_marks_slam_tables_and_keeps_the_untrained_note(tmp_path: Path) -> None:
    record_degenerate(tmp_path, "slam_aggregate", [UNTRAINED_NOTE])
    _record_cost_signal(tmp_path, np.full(500, 0.001))
    notes = recorded_degenerate(tmp_path)["slam_aggregate"]
    assert notes[0] == UNTRAINED_NOTE and "0.0% of the test features" in notes[1]
    # a rerun does not pile the note up; an informative cost map clears it
    _record_cost_signal(tmp_path, np.full(500, 0.001))
    assert len(recorded_degenerate(tmp_path)["slam_aggregate"]) == 2
    record_degenerate(tmp_path, "slam_aggregate", [])
    _record_cost_signal(tmp_path, np.r_[np.zeros(400), np.full(100, 0.6)])
    assert "slam_aggregate" not in recorded_degenerate(tmp_path)
