"""Builders for tiny on-disk sequences in the FORMAT.md (sim) and KITTI odometry layouts.

A uniquely named module (not conftest) so `import` cannot pick up another folder's conftest.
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
    write_tags_png,
    write_times,
)

W, H = 8, 6


def make_calib() -> StereoCalib:
    K = np.array([[50.0, 0.0, 4.0], [0.0, 50.0, 3.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.05, 0.02]
    return StereoCalib(K=K, baseline_m=0.12, K_sup=K * [[2], [2], [1]], T_cam_sup=T,
                       sup_size=(2 * W, 2 * H))


def make_poses(n: int) -> np.ndarray:
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    for i in range(n):
        a = 0.05 * i
        poses[i, :3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        poses[i, :3, 3] = [0.1 * i, 0.0, 0.5 * i]
    return poses


def rgb(i: int, w: int = W, h: int = H) -> np.ndarray:
    rng = np.random.default_rng(i)
    return rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)


def write_sim_sequence(
    path: Path, n: int = 3, extras: bool = True, meta_overrides: dict | None = None
) -> Path:
    """A complete, valid n-frame sim session; ``extras`` adds depth/supervisory/tags."""
    for i in range(n):
        write_rgb_png(path / "image_2" / f"{i:06d}.png", rgb(i))
        write_rgb_png(path / "image_3" / f"{i:06d}.png", rgb(100 + i))
        if extras:
            d = np.full((H, W), 2.0 + i, dtype=np.float32)
            d[0, 0] = np.nan
            write_depth_png(path / "depth" / f"{i:06d}.png", d)
            write_depth_png(path / "supervisory" / f"{i:06d}.png", d + 0.5)
            write_tags_png(path / "tags" / f"{i:06d}.png", np.full((H, W), 1 << i, np.uint16))
    write_calib(path / "calib.txt", make_calib())
    poses = make_poses(n)
    write_poses(path / "poses.txt", poses)
    ref = poses.copy()
    ref[:, :3, 3] += 0.01
    write_poses(path / "reference_poses.txt", ref)
    write_times(path / "times.txt", np.arange(n) * 0.1)
    meta = {
        "environment": path.parent.name, "session": path.name, "weather": "clear", "seed": 7,
        "generator_version": "test", "width": W, "height": H, "fps": 10, "num_frames": n,
        "hard_cases": ["glare"], "tag_legend": {"0": "glare"}, "complete": True,
    }
    meta.update(meta_overrides or {})
    write_json_atomic(path / "meta.json", meta)
    return path


# Real KITTI odometry sequence 00 calib.txt (P2 carries the cam0 -> cam2 offset).
KITTI_CALIB = """\
P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P2: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 4.538225000000e+01 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 -1.130887000000e-01 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 3.779761000000e-03
P3: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.372877000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 2.369057000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 4.915215000000e-03
Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 -7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01
"""  # noqa: E501
