"""hard_case_effects: per-tag error rates on hand-built frames where the answer is known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ipr_exp.evaluation import hard_case_effects as hce

NAMES = ["puddles", "glare"]
FB = 100.0  # fx * baseline (px m): depth 10 m <-> disparity 10 px


def _frame() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """10x30 frame at 10 m (columns 0-9 have no match in the right image); columns 10-13:
    puddles, 14-17: glare (rows 0-4 of columns 10-11 carry both), 18-29 untagged."""
    gt = np.full((10, 30), 10.0, np.float32)
    tags = np.zeros((10, 30), np.uint16)
    tags[:, 10:14] = 1  # puddles (bit 0)
    tags[:, 14:18] = 2  # glare (bit 1)
    tags[:5, 10:12] |= 2
    est = gt.copy()
    return gt, tags, est


def test_pixel_rates_match_hand_count():
    gt, tags, est = _frame()
    est[:, 10:14] = 5.0  # every puddle pixel 5 m off: failure and disparity +10 px (bad)
    est[:, 20] = np.nan  # one untagged column without an estimate: failure and bad
    est[:, 21] = 10.5  # 0.5 m off: no failure; disparity 0.48 px: not bad
    eff = hce.PixelEffects(NAMES)
    eff.add(est, gt, tags, FB)
    t = eff.table("F", "test").set_index(["tag", "metric"])
    assert t.loc[("puddles", "failure_rate"), "error_in_tag"] == pytest.approx(1.0)
    assert t.loc[("puddles", "bad_2"), "error_in_tag"] == pytest.approx(1.0)
    assert t.loc[("puddles", "failure_rate"), "error_untagged"] == pytest.approx(1 / 12)
    assert t.loc[("puddles", "bad_2"), "error_untagged"] == pytest.approx(1 / 12)
    assert t.loc[("puddles", "failure_rate"), "ratio"] == pytest.approx(12.0)
    # glare: 40 own pixels + 10 shared with the (failed) puddles -> 10 / 50
    assert t.loc[("glare", "failure_rate"), "error_in_tag"] == pytest.approx(10 / 50)
    assert t.loc[("glare", "failure_rate"), "support_in_tag"] == 50
    assert t.loc[("puddles", "failure_rate"), "support_untagged"] == 120


def test_out_of_range_and_unmatchable_pixels_are_not_counted():
    gt, tags, est = _frame()
    gt[0, :] = 50.0  # beyond max_depth_m
    gt[1, :] = np.inf  # sky
    eff = hce.PixelEffects(NAMES, max_depth_m=20.0)
    eff.add(est, gt, tags, FB)
    t = eff.table("F", "s").set_index(["tag", "metric"])
    assert t.loc[("puddles", "failure_rate"), "support_untagged"] == 8 * 12
    assert t.loc[("puddles", "failure_rate"), "error_in_tag"] == 0.0
    # tags where the true match leaves the right image are never evaluated
    gt, tags, est = _frame()
    tags[:] = 0
    tags[:, :10] = 1
    eff2 = hce.PixelEffects(NAMES)
    eff2.add(est, gt, tags, FB)
    assert eff2.n[0] == 0 and "puddles" not in set(eff2.table("F", "s")["tag"])
    # a matcher's unsearchable left border is excluded too
    gt, tags, est = _frame()
    eff3 = hce.PixelEffects(NAMES)
    eff3.add(est, gt, tags, FB, border_px=18)
    assert (eff3.n[:2] == 0).all() and eff3.n[2] == 120


def test_shape_mismatch_is_an_error():
    gt, tags, est = _frame()
    with pytest.raises(ValueError, match="shape mismatch"):
        hce.PixelEffects(NAMES).add(est[:, :5], gt, tags, FB)


def test_textured_mask_separates_flat_from_textured():
    rng = np.random.default_rng(0)
    img = np.full((40, 40, 3), 120, np.uint8)
    img[:, 20:] = rng.integers(0, 255, (40, 20, 3), dtype=np.uint8)
    m = hce.textured_mask(img)
    assert not m[:, :15].any() and m[:, 25:].all()


def test_feature_effects_and_loss_precursors():
    err = np.array([1.0, 1.0, 9.0, 7.0, np.nan])
    tags = np.array([0, 0, 1, 1, 1])
    t = hce.feature_effects(err, tags, NAMES, "ORB-SLAM", "easy")
    assert len(t) == 1 and t.iloc[0]["tag"] == "puddles"
    assert t.iloc[0]["error_in_tag"] == pytest.approx(8.0)
    assert t.iloc[0]["ratio"] == pytest.approx(8.0)
    # frames 0-9; glare dominates frames 3-5, nothing dominates elsewhere
    fr = np.zeros((10, 2))
    fr[3:6, 1] = 0.6
    shares = hce.precursor_shares([6, 9], fr, window=3)
    assert shares.shape == (2, 2)
    lp = hce.loss_precursors(shares, NAMES, "ORB-SLAM", "easy", min_share=0.2)
    assert lp.iloc[0]["tag"] == "glare"
    assert lp.iloc[0]["error_in_tag"] == pytest.approx(0.5)
    assert lp.iloc[0]["error_untagged"] == pytest.approx(0.5)


def test_merge_and_verdicts(tmp_path):
    a = pd.DataFrame([hce._row("glare", "SGBM", "id", "bad_2", 0.5, 0.05, 10, 100),
                      hce._row("puddles", "SGBM", "id", "bad_2", 0.06, 0.05, 10, 100)])
    b = pd.DataFrame([hce._row("glare", "Net", "id", "failure_rate", 0.3, 0.1, 10, 100)])
    hce.write_effects(tmp_path, a, ["SGBM"])
    hce.write_effects(tmp_path, b, ["Net"])
    a2 = a.assign(error_in_tag=[0.9, 0.06])
    merged = hce.merge_into(tmp_path, a2, ["SGBM"])  # SGBM rows replaced, Net kept
    assert len(merged) == 3
    assert merged[merged.perception == "SGBM"]["error_in_tag"].max() == pytest.approx(0.9)
    v = hce.verdicts(merged).set_index(["perception", "tag"])
    assert v.loc[("SGBM", "glare"), "verdict"] == "hurts"
    assert v.loc[("SGBM", "puddles"), "verdict"] == "cosmetic"
    assert v.loc[("Net", "glare"), "verdict"] == "hurts"
    assert (tmp_path / "hard_case_effects.md").exists()


def test_tag_names_from_legend():
    assert hce.tag_names({"tag_legend": {"1": "glare", "0": "puddles"}}) == NAMES
    assert hce.tag_names({}) == []


def test_a_tag_is_compared_with_untagged_pixels_of_its_own_sessions_only():
    """Issue 30, item 5: a dark session (every pixel tagged) has no reference of its own;
    pooling it with a day session must not compare its pixels with the day's (another
    place and light): its ratio is not measurable, and the pooled row keeps the day only."""
    gt, tags, est = _frame()
    dark = hce.PixelEffects(NAMES)
    dark.add(est, gt, np.full_like(tags, 2), FB, session="night")  # every pixel glare
    day = hce.PixelEffects(NAMES)
    est2 = est.copy()
    est2[:, 20] = np.nan
    day.add(est2, gt, tags, FB, session="day")
    assert np.isnan(dark.table("F", "dark")["ratio"]).all()
    assert dark.table("F", "dark")["support_untagged"].eq(0).all()
    t = hce.effects_table({"dark": dark, "day": day}, "F")
    t = t[t["split"] == "all"].set_index(["tag", "metric"])
    assert t.loc[("glare", "failure_rate"), "error_untagged"] == pytest.approx(1 / 12)
    assert t.loc[("glare", "failure_rate"), "support_in_tag"] == 50  # the day's glare only
    both = hce.PixelEffects(NAMES)
    both.absorb(dark)
    both.absorb(day)
    assert both.n[1] == 200 + 50 and set(both.sessions) == {"night", "day"}
    with pytest.raises(ValueError, match="cannot pool"):
        both.absorb(hce.PixelEffects(["other"]))
    v = hce.verdicts(hce.effects_table({"dark": dark}, "F")).set_index("tag")
    assert v.loc["glare", "verdict"] == hce.NOT_MEASURABLE


def test_slam_feature_effects_compare_within_sessions():
    # session 0: glare features err 4 px, untagged 1 px; session 1: untagged only, 10 px
    errors = np.array([4.0, 4.0, 1.0, 1.0, 10.0, 10.0])
    tags = np.array([2, 2, 0, 0, 0, 0])
    sess = np.array([0, 0, 0, 0, 1, 1])
    row = hce.feature_effects(errors, tags, NAMES, "ORB", "s", sess).iloc[0]
    assert row["ratio"] == pytest.approx(4.0) and row["support_untagged"] == 2
    pooled = hce.feature_effects(errors, tags, NAMES, "ORB", "s").iloc[0]
    assert pooled["ratio"] == pytest.approx(4.0 / 5.5)  # without sessions: one pool
    only = hce.feature_effects(errors[:2], tags[:2], NAMES, "ORB", "s", sess[:2]).iloc[0]
    assert np.isnan(only["ratio"])


def test_effects_table_adds_pooled_rows_and_tag_shares():
    gt, tags, est = _frame()
    a, b = hce.PixelEffects(NAMES), hce.PixelEffects(NAMES)
    a.add(est, gt, tags, FB)
    b.add(est, gt, tags, FB)
    t = hce.effects_table({"x": a, "y": b}, "F")
    assert set(t["split"]) == {"x", "y", "all"}
    pooled = t[(t.split == "all") & (t.tag == "glare") & (t.metric == "bad_2")].iloc[0]
    assert pooled["support_in_tag"] == 100
    assert set(hce.effects_table({"x": a}, "F")["split"]) == {"x"}
    sh = hce.tag_shares(tags, 2)
    assert sh == pytest.approx([40 / 300, 50 / 300])
