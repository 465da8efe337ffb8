"""Repeated SLAM runs: a repeat's perturbation is seeded, repeats differ, and the numbers do
not depend on how many worker processes ran them."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.data.sim_format import load_sequence
from ipr_exp.data.street_scene import write_street_session
from ipr_exp.evaluation import slam_runs
from ipr_exp.perception.vslam import SlamSettings

SETTINGS = SlamSettings(n_features=400, n_levels=3, fast_threshold=6, min_matches=6,
                        min_tracked=8, failure_keyframes=0)


@pytest.fixture(scope="module")
def seq(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("street")
    return load_sequence(write_street_session(root / "s000", 12, 160, 120, seed=3))


def test_perturbation_is_seeded_and_differs_between_repeats(seq) -> None:
    p1 = slam_runs.Perturbation.of_repeat(1, 2, 2.0, seed=0)
    a = list(p1.frames(seq, "city_s000"))
    b = list(slam_runs.Perturbation.of_repeat(1, 2, 2.0, seed=0).frames(seq, "city_s000"))
    assert [f.index for f in a] == list(range(2, 12))  # repeat 1 starts 2 frames in
    assert all(np.array_equal(x.left, y.left) and np.array_equal(x.right, y.right)
               for x, y in zip(a, b, strict=True))
    clean = seq[2].left.astype(float)
    diff = a[0].left.astype(float) - clean
    assert 1.0 < diff.std() < 3.0 and abs(diff.mean()) < 0.3  # ~2 grey levels of noise
    other = next(slam_runs.Perturbation.of_repeat(2, 2, 2.0, seed=0).frames(seq, "city_s000"))
    assert other.index == 4
    reseeded = next(slam_runs.Perturbation.of_repeat(1, 2, 2.0, seed=1).frames(seq,
                                                                             "city_s000"))
    assert not np.array_equal(reseeded.left, a[0].left)
    p0 = next(slam_runs.Perturbation.of_repeat(0, 2, 0.0, seed=0).frames(seq, "x"))
    assert np.array_equal(p0.left, seq[0].left)  # no noise: the session's own frames
    with pytest.raises(ValueError, match="start_step_frames"):
        next(slam_runs.Perturbation.of_repeat(6, 2, 0.0, 0).frames(seq, "x"))


def _jobs(seq, repeats: int) -> list[slam_runs.SessionJob]:
    return [slam_runs.SessionJob(order=r, dataset="challenging", trajectory="city_s000",
                                 seq=seq, perturbation=slam_runs.Perturbation.of_repeat(
                                     r, 1, 1.0, seed=0), settings=SETTINGS, delta_m=2.0,
                                 keep_logs=r == 0) for r in range(repeats)]


def test_runs_are_the_same_serial_and_in_two_workers(seq) -> None:
    serial = slam_runs.run_jobs(_jobs(seq, 3), workers=1)
    parallel = slam_runs.run_jobs(_jobs(seq, 3), workers=2)
    assert [r.repeat for r in serial] == [0, 1, 2] == [r.repeat for r in parallel]
    assert all(r.method == slam_runs.ORB_SLAM for r in serial)  # no net, no oracle scale
    for a, b in zip(serial, parallel, strict=True):
        assert a.frames_tracked == b.frames_tracked > 0
        assert a.metrics == pytest.approx(b.metrics, nan_ok=True)
    assert serial[0].logs and not serial[1].logs  # repeat 0 keeps its frame logs
    assert serial[0].metrics != serial[1].metrics  # another start and noise, another run


def test_finished_jobs_are_stored_and_read_back_instead_of_rerun(seq, tmp_path,
                                                               monkeypatch) -> None:
    """A killed evaluate resumes: stored jobs come back equal (poses, logs, metrics) without
    running SLAM; a job whose settings changed, or a corrupt file, runs again."""
    from dataclasses import replace

    from ipr_exp.evaluation import slam_run_store

    store = tmp_path / "jobs"
    first = slam_runs.run_jobs(_jobs(seq, 2), workers=1, store=store)
    assert sorted(p.name for p in store.iterdir()) == ["job00000.npz", "job00001.npz"]
    calls: list[int] = []
    real = slam_runs.run_job
    monkeypatch.setattr(slam_runs, "run_job", lambda job: calls.append(job.order) or real(job))
    again = slam_runs.run_jobs(_jobs(seq, 2), workers=1, store=store)
    assert calls == []
    for a, b in zip(first, again, strict=True):
        assert (a.method, a.repeat, a.failures, a.frames_tracked) == \
            (b.method, b.repeat, b.failures, b.frames_tracked)
        assert a.metrics == pytest.approx(b.metrics, nan_ok=True)
        assert [s.frames for s in a.subtrajectories] == [s.frames for s in b.subtrajectories]
        assert all(np.allclose(x, y) for s, t in zip(a.subtrajectories, b.subtrajectories,
                                                     strict=True)
                   for x, y in zip(s.poses, t.poses, strict=True))
        assert len(a.logs) == len(b.logs)
        for la, lb in zip(a.logs, b.logs, strict=True):
            assert la.event == lb.event and np.allclose(la.uv, lb.uv)
            assert np.array_equal(la.point_ids, lb.point_ids)
    changed = [replace(j, settings=replace(SETTINGS, n_features=300)) if j.order == 1 else j
               for j in _jobs(seq, 2)]
    slam_runs.run_jobs(changed, workers=1, store=store)
    assert calls == [1]
    slam_run_store.path_of(store, changed[0]).write_bytes(b"truncated")
    slam_runs.run_jobs(changed, workers=1, store=store)
    assert calls == [1, 0]
