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
    assert all(len(fl.chi2) == len(fl.uv) == len(fl.n_seen) for fl in tracked)
    path = save_logs(tmp_path / "s.npz", slam.logs, slam.failures, [0, 1])
    logs, fails, maps = load_logs(path)
    assert fails == [8] and maps == [0, 1] and len(logs) == len(slam.logs)
    assert np.allclose(logs[5].chi2, slam.logs[5].chi2)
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
