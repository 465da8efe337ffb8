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


def test_failure_table_names_the_tag_before_each_failure() -> None:
    from types import SimpleNamespace

    from ipr_exp.evaluation.slam_hard_cases import failure_table

    n = 10
    poses = np.stack([np.eye(4)] * n)
    poses[:, 2, 3] = 0.5 * np.arange(n)  # 0.5 m per frame
    tags = np.zeros((n, 4, 4), np.uint8)
    tags[5:8, :3] = 1 << 1  # "own_shadow" covers 3/4 of frames 5-7
    meta = {"tag_legend": {"0": "puddles", "1": "own_shadow"}}
    frames = [SimpleNamespace(tags=t) for t in tags]
    seq = type("S", (), {"meta": meta, "has_tags": True, "poses": poses,
                         "__getitem__": lambda self, i: frames[i]})()
    runs = {("challenging", "city_s003", "ORB-SLAM"): SimpleNamespace(failures=[8, 3])}
    tab = failure_table(runs, {("challenging", "city_s003"): seq}, window=3, min_share=0.2)
    assert list(tab["frame"]) == [8, 3]
    assert list(tab["dominant_tag"]) == ["own_shadow", "none"]
    assert tab["tag_share"].iloc[0] == np.float64(0.75)
    assert tab["distance_m"].iloc[0] == 4.0
