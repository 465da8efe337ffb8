"""``cost_memory="point_mean"``: an edge reads its map point's running mean of the cost
map's costs at the point's observations (one per frame, this frame's included) instead of
the current frame's cost at the feature (REFERENCE.md s3, ``"frame"``)."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.street_scene import write_street_session
from ipr_exp.evaluation import slam_runs
from ipr_exp.evaluation.slam_run_store import job_key
from ipr_exp.perception.vslam import SlamSettings, StereoSlam
from ipr_exp.perception.vslam.map import MapPoint


def test_a_point_remembers_one_cost_per_frame_and_returns_their_mean() -> None:
    mp = MapPoint(0, np.zeros(3), np.zeros(32, np.uint8), 0, 1.0, 0)
    assert mp.remember_cost(5, 0.2) == pytest.approx(0.2)
    assert mp.remember_cost(5, 0.9) == pytest.approx(0.2)  # a second optimisation, same frame
    assert mp.remember_cost(6, 0.8) == pytest.approx(0.5)
    assert mp.remember_cost(8, 0.5) == pytest.approx(0.5)
    assert mp.cost_n == 3


def test_an_unknown_cost_memory_is_named() -> None:
    with pytest.raises(ValueError, match="cost_memory: 'point_max' is not one of frame, "
                                         "point_mean"):
        SlamSettings(cost_memory="point_max")


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    root = tmp_path_factory.mktemp("street")
    return load_sequence(write_street_session(root / "s000", 12, 320, 240, seed=3))


class _Alternating:
    """A cost map that is 0.75 everywhere on even frames and 0 on odd ones."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, left: np.ndarray) -> np.ndarray:
        self.n += 1
        return np.full(left.shape[:2], 0.75 if (self.n - 1) % 2 == 0 else 0.0, np.float32)


def _run(seq, memory: str, cost_fn) -> StereoSlam:
    from helpers import run_slam

    return run_slam(seq, SlamSettings(cost_memory=memory), cost_fn)


def test_each_edge_reads_its_points_mean_cost_and_a_constant_map_changes_nothing(seq) -> None:
    frame = _run(seq, "frame", _Alternating())
    point = _run(seq, "point_mean", _Alternating())
    tracked = [fl for fl in point.logs if fl.event == "tracked"]
    assert len(tracked) >= 5
    # "frame": every edge has the frame's own cost
    for fl in frame.logs:
        if fl.event == "tracked":
            assert np.all(fl.cost == (0.75 if fl.index % 2 == 0 else 0.0))
    # "point_mean": each edge has its point's mean over the frames that saw it so far,
    # recomputed here from the logs of the frames that kept the point (a frame can also
    # remember a point its final optimisation dropped, so a few edges differ)
    seen: dict[int, list[float]] = {}
    match = mixed = n = 0
    for fl in tracked:
        own = 0.75 if fl.index % 2 == 0 else 0.0
        for pid, c in zip(fl.point_ids.tolist(), fl.cost.tolist(), strict=True):
            seen.setdefault(pid, []).append(own)
            match += abs(c - np.mean(seen[pid])) < 1e-9
            mixed += 0.0 < c < 0.75
            n += 1
    assert match > 0.9 * n, (match, n)
    assert mixed > 0.3 * n  # the memory mixes frames: neither 0 nor 0.75
    # a constant cost map: the mean is the cost, so the run is "frame"'s exactly
    const = _run(seq, "frame", lambda left: np.full(left.shape[:2], 0.4, np.float32))
    const_p = _run(seq, "point_mean", lambda left: np.full(left.shape[:2], 0.4, np.float32))
    for a, b in zip(const.logs, const_p.logs, strict=True):
        assert (a.T_wc is None) == (b.T_wc is None)
        if a.T_wc is not None:
            np.testing.assert_allclose(a.T_wc, b.T_wc, atol=1e-12)


def test_the_default_memory_keeps_stored_job_keys_and_point_mean_changes_them(seq) -> None:
    def key(**kw) -> str:
        return job_key(slam_runs.SessionJob(0, "challenging", "street/s000", seq,
                                            slam_runs.Perturbation(0), SlamSettings(**kw),
                                            1.0))

    assert key() == key(cost_memory="frame")
    assert key() != key(cost_memory="point_mean")
