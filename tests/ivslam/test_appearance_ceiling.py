"""The appearance ceiling of scripts/labels_vs_pose_oracle.py --tags, on known answers."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from helpers import REPO

sys.path.insert(0, str(REPO / "scripts"))
from labels_vs_pose_oracle import appearance_ceiling  # noqa: E402


def test_a_tag_that_marks_the_bad_edges_ranks_them_only_where_other_sessions_say_so() -> None:
    """Sessions a, b, e: tag 2 edges are bad, so in b the cross-fitted mean (from a, e and
    c) ranks b's bad edges first; in session c tag 2 edges are *good*, and the means from
    a, b and e rank c's edges backwards. The frame's mean oracle cost ranks frames whose edges
    are all bad or all good perfectly."""
    tag = np.array([0, 0, 2, 2])
    bad = np.array([0.0, 0.1, 0.9, 1.0])
    frame = np.array([0, 0, 1, 1])
    out = appearance_ceiling({"a": (tag, bad, frame), "b": (tag, bad, frame),
                              "e": (tag, bad, frame), "c": (tag, bad[::-1].copy(), frame)})
    assert out["a"][0] == 0.5  # half the edges carry a tag
    assert out["b"][1] == pytest.approx(1.0)
    assert out["c"][1] == pytest.approx(0.0)
    assert out["a"][2] == out["c"][2] == pytest.approx(1.0)
    # a tag set no other session has gets their mean: no ranking (AUROC 0.5)
    alone = appearance_ceiling({"a": (tag, bad, frame), "d": (tag + 1, bad, frame)})
    assert alone["d"][1] == pytest.approx(0.5)
