"""Tiny stereo datasets with consistent geometry (uniquely named: not a conftest).

Each frame: a random-texture background plane and a nearer box; the right image is the
left one resampled with the ground-truth disparity, so a stereo net can learn from it.
The supervisory depth is ground truth plus noise with some holes (autonomous supervision).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ipr_exp.data import (
    StereoCalib,
    write_calib,
    write_depth_png,
    write_json_atomic,
    write_poses,
    write_rgb_png,
    write_times,
)

FX, BASELINE = 40.0, 0.5  # f b = 20 px m


def make_calib(w: int, h: int) -> StereoCalib:
    K = np.array([[FX, 0.0, w / 2], [0.0, FX, h / 2], [0.0, 0.0, 1.0]])
    return StereoCalib(K=K, baseline_m=BASELINE, K_sup=K, T_cam_sup=np.eye(4), sup_size=(w, h))


def make_frame(rng: np.random.Generator, w: int, h: int) -> tuple[np.ndarray, ...]:
    depth = np.full((h, w), rng.uniform(6.0, 12.0), dtype=np.float32)
    y0, x0 = rng.integers(0, h // 2), rng.integers(0, w // 2)
    depth[y0:y0 + h // 3, x0:x0 + w // 3] = rng.uniform(2.0, 4.0)
    depth[: h // 6] = np.nan  # sky: no ground truth
    disp = np.nan_to_num(FX * BASELINE / depth, nan=0.0)
    tex = rng.integers(0, 256, size=(h, w + 32, 3)).astype(np.float32)
    left = tex[:, :w]
    xs = np.arange(w)[None, :] + disp  # right(x) = left(x + d)
    xi = np.clip(np.round(xs).astype(int), 0, w + 31)
    right = np.take_along_axis(tex, np.repeat(xi[..., None], 3, axis=2), axis=1)
    sup = depth + rng.normal(0, 0.05, depth.shape).astype(np.float32)
    sup[rng.random(depth.shape) < 0.1] = np.nan
    return left.astype(np.uint8), right.astype(np.uint8), depth, sup.astype(np.float32)


def write_session(path: Path, n: int, w: int, h: int, seed: int) -> Path:
    rng = np.random.default_rng(seed)
    for i in range(n):
        left, right, depth, sup = make_frame(rng, w, h)
        write_rgb_png(path / "image_2" / f"{i:06d}.png", left)
        write_rgb_png(path / "image_3" / f"{i:06d}.png", right)
        write_depth_png(path / "depth" / f"{i:06d}.png", depth)
        write_depth_png(path / "supervisory" / f"{i:06d}.png", sup)
    write_calib(path / "calib.txt", make_calib(w, h))
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, 2, 3] = np.arange(n) * 0.5
    write_poses(path / "poses.txt", poses)
    write_times(path / "times.txt", np.arange(n) * 0.1)
    write_json_atomic(path / "meta.json", {
        "environment": path.parent.name, "session": path.name, "weather": "clear",
        "seed": seed, "generator_version": "test", "width": w, "height": h, "fps": 10,
        "num_frames": n, "hard_cases": [], "tag_legend": {}, "complete": True})
    return path


def write_dataset(root: Path, n: int = 4, w: int = 64, h: int = 48) -> Path:
    """city/s000..s002 and neighborhood/s000."""
    for k, rel in enumerate(["city/s000", "city/s001", "city/s002", "neighborhood/s000"]):
        write_session(root / rel, n, w, h, seed=10 + k)
    return root
