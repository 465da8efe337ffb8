"""The labeler's coverage of a drive: statuses, keyframes labelled, the index and table."""

from __future__ import annotations

import pytest

from ipr_exp.evaluation.label_coverage import INDEX_COLUMNS, LabelCoverage


def test_label_coverage_counts_statuses_and_the_keyframe_share() -> None:
    tally = LabelCoverage()
    assert tally.coverage == 0.0 and list(tally.index().columns) == INDEX_COLUMNS
    tally.keyframes = 4
    for status in ("labelled", "labelled", "pose_gate", "labelled"):
        tally.count(status)
    tally.count("empty_mask")
    tally.labelled_keyframes = 3
    tally.rows += [dict.fromkeys(INDEX_COLUMNS, 0), dict.fromkeys(INDEX_COLUMNS, 1)]
    assert tally.coverage == pytest.approx(0.75)
    m = tally.metrics()
    assert m["labelled_frames"] == 2 and m["frames_labelled"] == 3 and m["frames_pose_gate"] == 1
    row = tally.table().iloc[0]
    assert row["frames"] == 5 and row["keyframe_coverage"] == pytest.approx(0.75)
    assert len(tally.index()) == 2
