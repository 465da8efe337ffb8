"""Spatio-temporal labels: normalised chi2, the frame gate on constructed poses, GP cost maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ipr_exp.labelers.costmap_gp import CostmapGP
from ipr_exp.labelers.spatiotemporal import (
    SpatioTemporalLabeler,
    normalised_chi2,
    pose_chi2,
    relative_pose_error,
)
from ipr_exp.perception.vslam.records import FrameLog


def _T(yaw: float, t: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0, yaw, 0]).as_matrix()
    T[:3, 3] = t
    return T


def test_normalised_chi2_uses_3dof_quantiles() -> None:
    s = normalised_chi2(np.array([0.0, 2.366, 11.345, 50.0, np.inf]))
    assert s == pytest.approx([0.0, 0.0, 1.0, 1.0, 1.0], abs=1e-3)


def test_pose_chi2_closed_form() -> None:
    a, b = _T(0, (0, 0, 0)), _T(0.0, (0, 0, 2.0))
    b_est = _T(0.01, (0.05, 0, 2.0))
    e = relative_pose_error(a, b_est, a, b)
    assert e[:3] == pytest.approx([0, 0.01, 0], abs=1e-9)
    assert pose_chi2(e) == pytest.approx(2e3 * 0.01**2 + 2e2 * float(np.sum(e[3:] ** 2)))


def _logs(poses: np.ndarray, kf_every: int = 5) -> list[FrameLog]:
    out = []
    for i, T in enumerate(poses):
        fl = FrameLog(i, 0.1 * i, "init" if i == 0 else "tracked", 0, T, keyframe=i % kf_every
                      == 0)
        fl.uv = np.array([[10.0 + i, 20.0], [50.0, 60.0], [80.0, 30.0], [5, 5], [40, 40],
                          [70, 70]])
        fl.chi2 = np.array([0.5, 20.0, 3.0, 1.0, 1.0, 1.0])
        fl.n_seen = np.array([5, 5, 1, 5, 5, 5])
        fl.inlier = np.ones(6, bool)
        out.append(fl)
    return out


def test_frame_gate_on_constructed_poses() -> None:
    ref = np.stack([_T(0, (0, 0, 0.5 * i)) for i in range(40)])
    times = 0.1 * np.arange(40)
    lab = SpatioTemporalLabeler(min_back=20, max_back=35)
    good = _logs(ref)
    drift = _logs(np.stack([_T(0.0, (0.02 * i, 0, 0.5 * i)) for i in range(40)]))
    labels = {fl.index: fl for fl in lab.error_samples(good, ref, times=times)}
    assert labels[10].status == "no_keyframe"  # nothing 20-35 frames back yet
    assert labels[30].status == "labelled" and labels[30].gate_chi2 == pytest.approx(0.0)
    # 0.02 m/frame lateral drift over 25 frames: 0.5 m -> chi2 = 200 * 0.25 = 50 > 12.59
    dl = {fl.index: fl for fl in lab.error_samples(drift, ref, times=times)}
    assert dl[30].status == "pose_gate" and dl[30].gate_chi2 > 12.59
    # the motion gate: a robot standing still is not labelled
    still = np.stack([np.eye(4)] * 40)
    sl = {fl.index: fl for fl in lab.error_samples(_logs(still), still, times=times)}
    assert sl[30].status == "motion_gate"
    # the information follows the camera: at a quarter of KITTI's focal length the pose is
    # 4x less precise, so the same drift scores 1/16 of the chi2 and passes the gate
    scaled = SpatioTemporalLabeler(min_back=20, max_back=35, info_reference_focal_px=718.0)
    assert scaled.gate(drift, 30, ref, times, 718.0)[1] == pytest.approx(dl[30].gate_chi2)
    quarter = scaled.gate(drift, 30, ref, times, 718.0 / 4)
    assert quarter[0] == "labelled" and quarter[1] == pytest.approx(dl[30].gate_chi2 / 16)
    # features seen fewer than 3 times are dropped
    assert len(labels[30].uv) == 5
    assert labels[30].value[1] == pytest.approx(1.0) and labels[30].value[0] == 0.0


def test_gp_costmap_on_a_constructed_sparse_pattern() -> None:
    """High values on the left half, low on the right: the map follows, the mask covers
    only where features are (the empty bottom band stays unmasked)."""
    gp = CostmapGP(reference_width=960)
    h, w = 480, 960
    xs, ys = np.meshgrid(np.arange(10, w, 20), np.arange(10, 300, 20))
    uv = np.c_[xs.ravel(), ys.ravel()].astype(float)
    vals = (uv[:, 0] < w / 2).astype(float)
    cost, mask = gp.fit_predict(uv, vals, (h, w))
    assert cost.shape == (h, w) and mask.shape == (h, w)
    assert cost[150, 100] > 0.8 and cost[150, 860] < 0.1
    assert mask[150, 100] and mask[150, 860]
    assert not mask[460, 480]
    assert 0.0 <= cost.min() and cost.max() <= 1.0
    empty_cost, empty_mask = gp.fit_predict(np.zeros((0, 2)), np.zeros(0), (h, w))
    assert not empty_mask.any() and np.allclose(empty_cost, 0.0)


def test_sparse_labels_keep_each_features_own_value_where_the_gp_blends_them() -> None:
    """Two neighbours 12 px apart, one good (0) and one bad (1), on a 320 px image: the GP at
    the default profile's length scale pulls each towards the other; the sparse labels
    keep 0 and 1 at their pixels, average where disks overlap, and mask nothing else."""
    from ipr_exp.labelers.costmap_gp import paint_sparse

    uv = np.array([[100.0, 120.0], [112.0, 120.0], [300.0, 10.0], [-5.0, 3.0]])
    val = np.array([0.0, 1.0, 0.5, 1.0])  # the last feature is off the image
    gp = SpatioTemporalLabeler(gp={"length_scale_px": 150.0, "var_threshold": 300.0})
    sparse = SpatioTemporalLabeler(sparse_radius_px=21.0)  # 7 px at 320 px width
    from ipr_exp.labelers.spatiotemporal import FrameLabel

    lab = FrameLabel(0, uv, val, 0.0, "labelled")
    g, _ = gp.costmap(lab, (240, 320))
    assert g[120, 100] > 0.25 and g[120, 112] < 0.75  # blended: 0.38 and 0.68
    c, m = sparse.costmap(lab, (240, 320))
    assert c[120, 100] == pytest.approx(0.0) and c[120, 112] == pytest.approx(1.0)
    assert c[120, 106] == pytest.approx(0.5)  # both disks: their mean
    assert c[10, 300] == pytest.approx(0.5) and m[10, 300]
    assert not m[120, 100 + 20] and not m[200, 200]
    # each disk has radius 7: 149 pixels (the off-image feature paints nothing)
    disk = paint_sparse(uv[2:3], val[2:3], (240, 320), 7.0)[1]
    assert disk.sum() == 149
    assert not paint_sparse(uv[3:], val[3:], (240, 320), 7.0)[1].any()


def test_point_mean_labels_give_every_observation_its_map_points_mean() -> None:
    """Every frame sees map points 1-6; point 1's error is 0 everywhere but frame 31 (1):
    "point_mean" gives it 1 / (labelled frames) in every labelled frame, a point that is bad
    wherever seen stays 1, and a frame the pose gate rejects neither counts nor changes. The
    default keeps each observation's own error."""
    ref = np.stack([_T(0, (0, 0, 0.5 * i)) for i in range(40)])
    times = 0.1 * np.arange(40)
    logs = _logs(ref)
    for fl in logs:
        fl.point_ids = np.arange(1, 7)
    logs[31].chi2[0] = 50.0
    logs[32].T_wc = _T(0.0, (1.0, 0, 0.5 * 32))  # a wrong pose: gated
    logs[32].chi2[0] = 50.0
    own = {f.index: f for f in SpatioTemporalLabeler(5, 10).error_samples(logs, ref,
                                                                          times=times)}
    pm = {f.index: f for f in SpatioTemporalLabeler(5, 10, label_scope="point_mean")
          .error_samples(logs, ref, times=times)}
    assert own[30].value[0] == 0.0 and own[31].value[0] == 1.0
    assert pm[32].status == "pose_gate"
    labelled = [f for f in pm.values() if f.status == "labelled"]
    assert 20 < len(labelled) < 40
    for f in labelled:
        assert f.value[0] == pytest.approx(1.0 / len(labelled))
        assert f.value[1] == pytest.approx(1.0) and f.value[3] == pytest.approx(0.0)
    assert pm[32].value[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="label_scope"):
        SpatioTemporalLabeler(label_scope="points")
