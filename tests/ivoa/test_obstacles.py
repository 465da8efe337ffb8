"""Obstacle detection on a synthetic ground plane plus a box, and the patch grid."""

from __future__ import annotations

import numpy as np
import pytest
from ivoa_synth import CAM_H, Box, Scene, intrinsics, render

from ipr_exp.perception.obstacles import ObstacleDetector, PatchGrid

W, H = 160, 120


def test_ground_plane_and_box() -> None:
    K = intrinsics(W, H)
    _, depth, _ = render(Scene(boxes=[Box(-0.5, 0.5, 6.0, 7.0, 1.0)]), K, W, H)
    det = ObstacleDetector(camera_height_m=CAM_H)
    pts = det.point_cloud(depth, K)
    ground = np.isfinite(depth) & (np.abs(depth - 6.0) > 0.05) & (depth < 6.0)
    assert np.nanmax(np.abs(pts[..., 2][ground])) < 1e-3       # road at height 0
    mask, rng = det.obstacles(depth, K)
    front = np.abs(depth - 6.0) < 1e-3
    assert mask[front & (pts[..., 2] > 0.35)].all()            # box face above 0.3 m
    assert not mask[ground].any()
    assert not mask[front & (pts[..., 2] < 0.25)].any()        # box bottom is road-level
    # Patch distances: the box patches at ~6 m (horizontal range >= forward distance).
    d = det.patch_distances(depth, K)
    hit = np.isfinite(d)
    assert hit.any() and np.all((d[hit] >= 6.0 - 1e-3) & (d[hit] < 6.3))
    # The grid marks the box cells occupied at 6 m ahead, in the middle.
    cells = det.grid(depth, K).cells
    assert cells[12, 9:11].max() == 1 and (cells[:5] != 1).all()


def test_negative_obstacle_below_ground() -> None:
    K = intrinsics(W, H)
    _, depth, _ = render(Scene(), K, W, H)
    hole = depth.copy()
    v = np.arange(H)[:, None].repeat(W, 1)
    # Lower the road 0.5 m for rows seeing 4-5 m: depth grows with the ray, as for a pit.
    sel = (depth > 4) & (depth < 5)
    hole[sel] = depth[sel] * (CAM_H + 0.5) / CAM_H
    det = ObstacleDetector(camera_height_m=CAM_H)
    mask, _ = det.obstacles(hole, K)
    assert mask[sel].all() and not mask[~sel & np.isfinite(depth)].any()
    assert v[sel].size  # the pit is in view


def test_patch_grid_scales_with_resolution() -> None:
    assert PatchGrid.scaled(960, 600) == PatchGrid(960, 600, 50, 30)
    g = PatchGrid.scaled(640, 480)
    assert (g.size, g.stride) == (37, 22)
    boxes = g.boxes
    assert boxes[:, 2].max() <= 640 and boxes[:, 3].max() <= 480 and len(boxes) == len(g)
    img = np.arange(480 * 640 * 3, dtype=np.uint32).reshape(480, 640, 3)
    crops = g.crops(img)
    u0, v0, u1, v1 = boxes[7]
    assert np.array_equal(crops[7], img[v0:v1, u0:u1])
    with pytest.raises(ValueError, match="patch grid"):
        g.windows(np.zeros((10, 10)))
