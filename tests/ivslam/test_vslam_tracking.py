"""SLAM on the ray-cast street: tracking, a blacked-out frame as a failure, resumed tracking."""

from __future__ import annotations

import numpy as np
import pytest

from ipr_exp.data.street_scene import street_frames
from ipr_exp.perception.vslam import SlamSettings, StereoSlam
from ipr_exp.perception.vslam.frontend import FrontendConfig, OrbFrontend
from ipr_exp.perception.vslam.logio import load_logs, save_logs
from ipr_exp.perception.vslam.tracker import run_sequence

SETTINGS = SlamSettings(n_features=600, n_levels=6, patch_size=19, cell_px=30,
                        max_disparity_px=80.0, search_radius_px=10.0,
                        local_search_radius_px=4.0, min_init_points=60, min_tracked=20,
                        failure_keyframes=0)


@pytest.fixture(scope="module")
def street() -> tuple:
    return street_frames(16, 320, 240, seed=4, black=(8,))


def test_stereo_matches_agree_with_true_depth(street: tuple) -> None:
    frames, calib = street
    fe = OrbFrontend(FrontendConfig(n_features=600, n_levels=6, patch_size=19, cell_px=30))
    fe.set_stereo(calib.fx, calib.baseline_m)
    f = fe.extract(frames[0].left, frames[0].right)
    st = np.flatnonzero(f.has_stereo)
    assert len(st) > 100
    u = np.rint(f.uv[st]).astype(int)
    gt = frames[0].depth[u[:, 1], u[:, 0]]
    rel = np.abs(f.depth[st] - gt) / gt
    assert np.nanmedian(rel) < 0.05


def test_blacked_out_frame_is_a_failure_and_tracking_resumes(street: tuple, tmp_path) -> None:
    frames, calib = street
    slam = run_sequence(StereoSlam(SETTINGS, calib), frames)
    events = [fl.event for fl in slam.logs]
    assert events[0] == "init"
    assert all(e == "tracked" for e in events[1:8])
    assert events[8] == "lost" and slam.failures == [8]
    assert events[9] == "init" and slam.logs[9].map_id == 1  # a new map
    assert all(e == "tracked" for e in events[10:])
    assert [s.map_id for s in slam.subtrajectories] == [0, 1]
    for st in slam.subtrajectories:  # each sub-trajectory is locally accurate
        est, gt = np.stack(st.poses), np.stack([frames[i].pose for i in st.frames])
        rel_est = np.linalg.inv(est[0]) @ est[-1]
        rel_gt = np.linalg.inv(gt[0]) @ gt[-1]
        assert np.linalg.norm(rel_est[:3, 3] - rel_gt[:3, 3]) < 0.1 * max(
            np.linalg.norm(rel_gt[:3, 3]), 1.0)
    tracked = [fl for fl in slam.logs if fl.event == "tracked"]
    ragged = ("chi2", "inlier", "n_seen", "cost", "point_ids")
    # every per-feature array of every frame (the inits too) has one entry per feature, so
    # the saved logs' concatenated arrays split back at the same offsets
    assert all(len(getattr(fl, k)) == len(fl.uv) for fl in slam.logs for k in ragged)
    assert all(len(fl.chi2) == len(fl.uv) == len(fl.n_seen) for fl in tracked)
    path = save_logs(tmp_path / "s.npz", slam.logs, slam.failures, [0, 1])
    logs, fails, maps = load_logs(path)
    assert fails == [8] and maps == [0, 1] and len(logs) == len(slam.logs)
    assert np.allclose(logs[5].chi2, slam.logs[5].chi2)
    for a, b in zip(logs, slam.logs, strict=True):
        assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ragged)
    assert logs[8].T_wc is None and logs[8].event == "lost"


def test_blank_sequence_records_skipped_frames_without_failure(street: tuple) -> None:
    """An empty feature set before initialisation is a recorded 'skipped' event."""
    frames, calib = street
    blank = np.zeros_like(frames[0].left)
    slam = StereoSlam(SETTINGS, calib)
    fl = slam.process(0, 0.0, blank, blank)
    assert fl.event == "skipped" and fl.n_features == 0 and slam.failures == []


def test_introspection_aware_budgets_follow_predicted_reliability() -> None:
    from ipr_exp.perception.vslam.frontend import cell_budgets

    cost = np.zeros((120, 160), np.float32)
    cost[:, :80] = 1.0  # left half predicted unreliable
    b = cell_budgets((120, 160), 40, 240, cost)
    assert b[:, :2].sum() == 0 and b[:, 2:].sum() >= 240
    uniform = cell_budgets((120, 160), 40, 240, None)
    assert (uniform == uniform.flat[0]).all()


def test_settings_follow_the_image_width() -> None:
    """Pixel settings and counts are given at 640 px and scale with the dataset's width."""
    base = SlamSettings()
    kitti = base.for_width(1226)
    assert kitti.n_features == round(1000 * 1226 / 640)
    assert kitti.search_radius_px == pytest.approx(15.0 * 1226 / 640)
    assert kitti.cell_px == round(40 * 1226 / 640) and kitti.patch_size == round(31 * 1226 / 640)
    small = base.for_width(160)
    assert small.patch_size == 11 and small.subpixel_window == 3  # floors
    assert small.fast_threshold == base.fast_threshold and small.min_tracked == base.min_tracked
    assert base.for_width(640) is base
    floored = SlamSettings(min_features=1000)  # the default profile's floor
    assert floored.for_width(320).n_features == 1000  # would be 500
    assert floored.for_width(320).max_new_points == 150  # the other counts still scale
    assert floored.for_width(1226).n_features == kitti.n_features  # above the floor
    assert SlamSettings(n_features=600, min_features=1000).for_width(640).n_features == 1000


def test_a_motion_prior_gone_wrong_is_recovered_by_pnp(monkeypatch) -> None:
    """A jump of three frames (1.5 m, the prediction 1 m off) breaks the constant-velocity
    search; the PnP fallback on descriptor matches still finds the pose. Without it,
    tracking is lost (or lands on a wrong pose)."""
    frames, calib = street_frames(14, 320, 240, seed=5)
    order = [0, 1, 2, 3, 4, 7, 8]

    def run(slam: StereoSlam) -> list:
        return [slam.process(frames[i].index, frames[i].timestamp, frames[i].left,
                             frames[i].right) for i in order]

    logs = run(StereoSlam(SlamSettings(failure_keyframes=0), calib))
    assert [fl.event for fl in logs] == ["init"] + ["tracked"] * 6
    align = frames[0].pose @ np.linalg.inv(logs[0].T_wc)
    est = align @ logs[5].T_wc
    assert np.linalg.norm(est[:3, 3] - frames[7].pose[:3, 3]) < 0.15
    blind = StereoSlam(SlamSettings(failure_keyframes=0), calib)
    monkeypatch.setattr(blind, "_track_pnp", lambda *a, **k: None)
    blind_logs = run(blind)
    if blind_logs[5].event == "tracked":  # then on a wrong pose
        est = frames[0].pose @ np.linalg.inv(blind_logs[0].T_wc) @ blind_logs[5].T_wc
        assert np.linalg.norm(est[:3, 3] - frames[7].pose[:3, 3]) > 0.5


def test_same_frames_give_the_same_trajectory(street: tuple) -> None:
    """Determinism: RANSAC PnP, the threaded right-image ORB and GTSAM repeat exactly."""
    frames, calib = street
    order = list(range(6)) + list(range(9, 16))  # a jump, so the PnP path runs too
    runs = []
    for _ in range(2):
        slam = StereoSlam(SETTINGS, calib)
        runs.append([slam.process(frames[i].index, frames[i].timestamp, frames[i].left,
                                  frames[i].right) for i in order])
    for a, b in zip(*runs, strict=True):
        assert a.event == b.event
        assert (a.T_wc is None and b.T_wc is None) or np.array_equal(a.T_wc, b.T_wc)
        assert np.array_equal(a.chi2, b.chi2)
