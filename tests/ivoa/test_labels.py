"""Label definitions of REFERENCE.md section 4 on hand-built cases, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from ivoa_synth import Box, Scene, intrinsics, render

from ipr_exp.data import register_depth
from ipr_exp.labelers.cross_sensor import (
    FN,
    FP,
    TN,
    TP,
    UNKNOWN,
    CrossSensorLabeler,
    classify,
)
from ipr_exp.perception.obstacles import ObstacleDetector

NAN = np.nan
W, H = 96, 72


def test_each_class_from_obstacle_distances() -> None:
    pred = np.array([5.0, NAN, 4.0, NAN, 2.0, 7.0])
    ref = np.array([5.2, NAN, NAN, 6.0, 4.0, 5.0])
    assert classify(pred, ref).tolist() == [TP, TN, FP, FN, FP, FN]


def test_tolerance_edge() -> None:
    # thr = max(0.5, 0.1 * ref): 0.5 m up to 5 m, then 10 % of the reference distance.
    ref = np.array([3.0, 3.0, 3.0, 3.0, 8.0, 8.0, 8.0])
    pred = np.array([2.5, 2.49, 3.5, 3.51, 7.25, 7.1, 8.9])
    assert classify(pred, ref).tolist() == [TP, FP, TP, FN, TP, FP, FN]
    # Tolerance from config.
    assert classify(np.array([0.7]), np.array([1.0]), tolerance_m=0.2).tolist() == [FP]


def _scene_depth(boxes: list[Box]) -> tuple[np.ndarray, np.ndarray]:
    K = intrinsics(W, H)
    _, depth, _ = render(Scene(boxes=boxes), K, W, H)
    return depth, K


def _labels(pred: np.ndarray, ref: np.ndarray, K: np.ndarray) -> np.ndarray:
    return CrossSensorLabeler().error_samples(pred, ref, K=K, detector=ObstacleDetector()).labels


def test_frame_labels_tp_tn_fn_fp() -> None:
    ref, K = _scene_depth([Box(-0.6, 0.6, 5.0, 6.0, 1.2)])
    labels = _labels(ref, ref, K)
    assert set(np.unique(labels)) <= {TP, TN, UNKNOWN} and (labels == TP).any()
    # F misses the box (no estimate there): its patches become FN.
    height = ObstacleDetector().point_cloud(ref, K)[..., 2]
    box = (height > 0.05) & (ref > 4.99) & (ref < 6.01)
    pred = ref.copy()
    pred[box] = NAN
    assert (_labels(pred, ref, K) == FN).sum() >= (labels == TP).sum() // 2
    # F sees the box 2 m too close: FP; 2 m too far: FN.
    closer, farther = ref.copy(), ref.copy()
    closer[box] -= 2.0
    farther[box] += 2.0
    assert (_labels(closer, ref, K)[labels == TP] == FP).all()
    assert (_labels(farther, ref, K)[labels == TP] == FN).all()
    # F hallucinates the box where the reference sees only road: FP.
    road, _ = _scene_depth([])
    got = _labels(ref, road, K)
    assert (got[labels == TP] == FP).all()


def test_max_range() -> None:
    near, K = _scene_depth([Box(-0.6, 0.6, 9.0, 9.5, 2.0)])
    far, _ = _scene_depth([Box(-0.6, 0.6, 11.0, 11.5, 2.0)])
    road, _ = _scene_depth([])
    assert (_labels(road, near, K) == FN).any()        # 9 m: within the 10 m range
    assert not (_labels(road, far, K) == FN).any()     # 11 m: out of range, no obstacle
    assert not (_labels(far, road, K) == FP).any()


def test_empty_obstacle_set_is_all_tn() -> None:
    road, K = _scene_depth([])
    det = ObstacleDetector()
    assert np.isnan(det.patch_distances(road, K)).all()
    labels = _labels(road, road, K)
    assert set(np.unique(labels)) <= {TN, UNKNOWN} and (labels == TN).any()
    assert (det.grid(road, K).cells != 1).all()


def test_nan_depth_handling() -> None:
    ref, K = _scene_depth([Box(-0.6, 0.6, 5.0, 6.0, 1.2)])
    # A reference without returns vouches for nothing: every patch unlabelled.
    assert (_labels(ref, np.full_like(ref, NAN), K) == UNKNOWN).all()
    # F without estimates detects nothing: obstacles of the reference are missed (FN).
    got = _labels(np.full_like(ref, NAN), ref, K)
    assert (got == FN).any() and not (got == FP).any() and not (got == TP).any()
    # inf and negative values are invalid too.
    bad = ref.copy()
    bad[:10] = np.inf
    bad[10:20] = -1.0
    assert np.isnan(CrossSensorLabeler.error_map(bad, ref)[:20]).all()


def test_wrong_size_depth_map_is_a_clear_error() -> None:
    ref, K = _scene_depth([])
    with pytest.raises(ValueError, match=r"estimated depth: depth map has shape \(10, 10\)"):
        _labels(np.ones((10, 10), np.float32), ref, K)
    with pytest.raises(ValueError, match="reference depth"):
        CrossSensorLabeler().error_samples(ref, np.ones((4, 4, 3)), K=K,
                                           detector=ObstacleDetector())
    with pytest.raises(ValueError, match="reference"):
        CrossSensorLabeler(reference="lidar")


def test_registered_supervisory_sensor_labels_like_ground_truth() -> None:
    """A supervisory sensor mounted 12 cm to the right, registered into the left camera,
    gives (nearly) the ground-truth labels: the cross-sensor pipeline is geometric."""
    boxes = [Box(-1.0, 0.2, 4.0, 5.0, 1.0), Box(1.0, 2.0, 7.0, 8.0, 0.8)]
    K = intrinsics(W, H)
    scene = Scene(boxes=boxes)
    _, gt, _ = render(scene, K, W, H, cam_x=0.0)
    K_sup = intrinsics(2 * W, 2 * H)
    _, sup_raw, _ = render(scene, K_sup, 2 * W, 2 * H, cam_x=0.12)
    T = np.eye(4)
    T[0, 3] = 0.12  # supervisory frame -> left camera
    sup = register_depth(sup_raw, K_sup, T, K, (W, H))
    assert np.nanmedian(np.abs(sup - gt)) < 0.1
    pred = gt.copy()
    pred[np.abs(gt - 4.0) < 0.5] -= 1.5  # some FP for both labelers to find
    lab = CrossSensorLabeler()
    det = ObstacleDetector()
    a = lab.error_samples(pred, sup, K=K, detector=det).labels
    b = lab.error_samples(pred, gt, K=K, detector=det).labels
    both = (a != UNKNOWN) & (b != UNKNOWN)
    assert both.sum() > 100 and (a[both] != b[both]).mean() < 0.03
    assert (a == FP).any()
