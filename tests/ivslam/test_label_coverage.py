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


def test_training_items_follow_the_nets_views_and_name_a_missing_column(tmp_path) -> None:
    from ipr_exp.experiments.ivslam import label_items

    tally = LabelCoverage()
    tally.rows.append({**dict.fromkeys(INDEX_COLUMNS, 0), "image": "l.png", "right": "r.png",
                       "costmap": "c.png", "mask": "m.png"})
    index = tmp_path / "index.csv"
    tally.index().to_csv(index, index=False)
    assert [tuple(p.name for p in i) for i in label_items(index, "left")] == [
        ("l.png", "c.png", "m.png")]
    assert [p.name for p in label_items(index, "stereo")[0]] == ["l.png", "c.png", "m.png",
                                                                 "r.png"]
    old = tally.index().drop(columns="right")  # an index written before the right image
    old.to_csv(index, index=False)
    assert len(label_items(index, "left")) == 1
    with pytest.raises(ValueError, match=r"index.csv: no column \['right'\].*label stage"):
        label_items(index, "stereo")
