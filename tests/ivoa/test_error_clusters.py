"""Cluster sources come from local tags: a frame-wide condition never wins (issue 30)."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.evaluation.clustering import NO_SOURCE, cluster_failures, patch_sources
from ipr_exp.labelers.cross_sensor import FN, FP

NAMES = ["glare", "low_light"]


def test_a_frame_wide_tag_is_never_a_source() -> None:
    frac = np.array([[0.5, 1.0], [0.0, 1.0], [0.05, 1.0]])
    assert list(patch_sources(frac, NAMES, 0.1)) == ["low_light", "low_light", "low_light"]
    assert list(patch_sources(frac, NAMES, 0.1, ("low_light",))) == ["glare", NO_SOURCE,
                                                                      NO_SOURCE]


def test_clusters_of_night_patches_are_named_by_their_local_tags() -> None:
    rng = np.random.default_rng(0)
    n = 40
    emb = np.concatenate([rng.normal(0, 0.1, (n, 4)), rng.normal(5, 0.1, (n, 4))])
    frac = np.zeros((2 * n, 2))
    frac[:, 1] = 1.0  # every patch is a night patch
    frac[: 3 * n // 4, 0] = 0.6  # three quarters of the first blob under glare
    patches = np.zeros((2 * n, 4, 4, 3), np.uint8)
    pred = np.full(2 * n, FP)
    truth = np.full(2 * n, FN)
    split = np.array(["ID"] * 2 * n)
    res = cluster_failures(emb, patches, frac, NAMES, pred, truth, split, k=2,
                           frame_wide_tags=["low_light"])
    t = res.table.set_index("size", drop=False).sort_values("purity", ascending=False)
    glare, dark = t.iloc[0], t.iloc[1]
    assert glare["dominant_source"] == "glare" and glare["purity"] == pytest.approx(0.75)
    assert dark["dominant_source"] == "" and dark["purity"] == 0.0
    assert dark["sourced_frac"] == 0.0
    assert (res.table["low_light_frac"] == 1.0).all()
    # without the frame-wide rule, night wins both clusters at purity 1
    plain = cluster_failures(emb, patches, frac, NAMES, pred, truth, split, k=2)
    assert set(plain.table["dominant_source"]) == {"low_light"}
