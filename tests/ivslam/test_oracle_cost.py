"""The oracle cost map: each feature's cost is its true reprojection error, mapped to [0, 1]
by knots fitted on training errors, read back by StereoSlam at the feature's pixel."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.introspection.oracle_cost import OracleScale, fit_scale, oracle_costmap
from ipr_exp.perception.vslam.records import FrameLog


def test_fit_scale_takes_the_training_quantiles_and_ignores_non_finite() -> None:
    e = np.r_[np.arange(101.0), np.nan, np.inf]
    s = fit_scale(e, 0.5, 0.9)
    assert (s.low_px, s.high_px, s.features) == (50.0, 90.0, 101)
    assert s(np.array([0.0, 50.0, 70.0, 90.0, 500.0])) == pytest.approx([0, 0, 0.5, 1, 1])
    with pytest.raises(ValueError, match="no scored training feature"):
        fit_scale(np.array([np.nan]), 0.5, 0.9)


def test_scale_round_trips_and_a_broken_file_names_itself(tmp_path) -> None:
    s = OracleScale(0.7, 3.2, 0.5, 0.9, 12)
    assert OracleScale.load(s.save(tmp_path / "o.json")) == s
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        OracleScale.load(bad)


def _log(index: int, event: str, uv: list[list[float]], ids: list[int]) -> FrameLog:
    n = len(ids)
    return FrameLog(index, 0.1 * index, event, 0, np.eye(4), uv=np.array(uv, float),
                    chi2=np.zeros(n), inlier=np.ones(n, bool), n_seen=np.ones(n, int),
                    cost=np.zeros(n), point_ids=np.array(ids))


def test_oracle_costmap_gives_each_feature_its_true_error_at_its_pixel() -> None:
    """Camera driving forward 1 m per frame; point 0 is static (error 0), point 1 slides
    1 px per frame (errors 1, 2, 3 px against its first observation). With knots 0.5 and
    2.5 px its costs are 0.25, 0.75, 1; its anchor (frame 0) takes their median."""
    K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
    poses = np.repeat(np.eye(4)[None], 4, axis=0)
    poses[:, 2, 3] = np.arange(4.0)
    X = np.array([[1.0, 0.5, 10.0], [-1.0, 0.0, 10.0]])

    def observe(i: int) -> list[list[float]]:
        pc = X - poses[i, :3, 3]
        return ((pc @ K.T)[:, :2] / pc[:, 2:]).tolist()

    logs = [_log(0, "init", observe(0), [0, 1])]
    for i in (1, 2, 3):
        uv = observe(i)
        uv[1][0] += i
        logs.append(_log(i, "tracked", uv, [0, 1]))
    cmap = oracle_costmap(logs, poses, lambda i: np.full((100, 100), 10.0 - i), K,
                          OracleScale(0.5, 2.5), (100, 100))
    assert cmap.frames == 4
    img = np.zeros((100, 100, 3), np.uint8)
    for fl, want in zip(logs, [0.75, 0.25, 0.75, 1.0], strict=True):
        m = cmap.frame_cost(fl.index, img)
        u, v = np.rint(fl.uv).astype(int).T
        assert m[v[0], u[0]] == pytest.approx(0.0)  # the static point
        assert m[v[1], u[1]] == pytest.approx(want)
        assert np.count_nonzero(m) == 1  # nothing but the features' pixels
    assert not cmap.frame_cost(99, img).any()  # a frame ORB-SLAM never tracked
    with pytest.raises(TypeError, match="frame index"):
        cmap(img)
