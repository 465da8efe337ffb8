"""A ray-cast textured street (ground plus two facades) for SLAM tests and benchmarks.

It gives exact stereo images, depth and poses without the MuJoCo simulator, so SLAM code can
be tested against known geometry, and the fps benchmark runs at any resolution.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ipr_exp.data.calib import StereoCalib, write_calib
from ipr_exp.data.io import (
    write_depth_png,
    write_json_atomic,
    write_poses,
    write_rgb_png,
    write_times,
)
from ipr_exp.data.sequence import Frame

TEX = 1024
TEXEL_M = 0.02


def texture(seed: int) -> np.ndarray:
    """Corner-rich texture: random blocks at several scales plus fine noise (wraps)."""
    rng = np.random.default_rng(seed)
    img = np.zeros((TEX, TEX), np.float32)
    for cells in (8, 32, 128):
        block = rng.uniform(0, 1, (cells, cells)).astype(np.float32)
        img += cv2.resize(block, (TEX, TEX), interpolation=cv2.INTER_NEAREST)
    img += 0.5 * rng.uniform(0, 1, (TEX, TEX)).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    img = (img - img.min()) / (img.max() - img.min())
    return (40 + 190 * img).astype(np.float32)


def street_calib(width: int, height: int, baseline: float = 0.5,
                 fovy_deg: float = 60.0) -> StereoCalib:
    f = (height / 2) / np.tan(np.radians(fovy_deg) / 2)
    K = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
    return StereoCalib(K=K, baseline_m=baseline)


def street_poses(n: int, speed_m: float = 0.5, yaw_amp: float = 0.15) -> np.ndarray:
    """T_world_cam: forward along z with a gentle weave (first pose identity)."""
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    for i in range(n):
        a = yaw_amp * np.sin(i / 15.0)
        poses[i, :3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        poses[i, :3, 3] = [0.8 * np.sin(i / 20.0), 0.0, speed_m * i]
    poses[:, :3, 3] -= poses[0, :3, 3]
    return poses


def _sample(tex: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear, wrapping texture lookup (remap needs < 32767 columns, so fold into rows)."""
    n = len(x)
    if n == 0:
        return np.zeros(0, np.float32)
    cols = 1024
    rows = -(-n // cols)
    pad = rows * cols - n
    mx = np.pad(x.astype(np.float32), (0, pad)).reshape(rows, cols)
    my = np.pad(y.astype(np.float32), (0, pad)).reshape(rows, cols)
    out = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1)[:n]


class StreetScene:
    """Ground at y = +cam_height and facades at x = +-half_width (OpenCV world axes)."""

    def __init__(self, calib: StereoCalib, width: int, height: int, seed: int = 0,
                 cam_height: float = 1.6, half_width: float = 6.0) -> None:
        self.calib, self.w, self.h = calib, width, height
        self.cam_height, self.half_width = cam_height, half_width
        self.tex = [texture(seed + k) for k in range(3)]
        u, v = np.meshgrid(np.arange(width) + 0.0, np.arange(height) + 0.0)
        self.rays = np.stack([(u - calib.cx) / calib.fx, (v - calib.cy) / calib.fy,
                              np.ones_like(u)], axis=-1).reshape(-1, 3)

    def render(self, T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(RGB uint8, z-depth float32) of the camera at T_wc."""
        d = self.rays @ T_wc[:3, :3].T
        c = T_wc[:3, 3]
        inf = np.full(len(d), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_g = np.where(d[:, 1] > 1e-6, (self.cam_height - c[1]) / d[:, 1], inf)
            t_r = np.where(d[:, 0] > 1e-6, (self.half_width - c[0]) / d[:, 0], inf)
            t_l = np.where(d[:, 0] < -1e-6, (-self.half_width - c[0]) / d[:, 0], inf)
        ts = np.stack([t_g, t_r, t_l], axis=1)
        ts[ts <= 0] = np.inf
        which = np.argmin(ts, axis=1)
        t = ts[np.arange(len(d)), which]
        hit = np.isfinite(t)
        t = np.where(hit, t, 200.0)
        p = c + d * t[:, None]
        a = np.where(which == 0, p[:, 0], p[:, 2])
        b = np.where(which == 0, p[:, 2], p[:, 1])
        gray = np.zeros(len(d), np.float32)
        for k in range(3):
            m = (which == k) & hit
            mx = (a[m] / TEXEL_M) % TEX
            my = (b[m] / TEXEL_M) % TEX
            gray[m] = _sample(self.tex[k], mx, my)
        gray[~hit] = 200.0
        img = np.clip(gray, 0, 255).astype(np.uint8).reshape(self.h, self.w)
        depth = (t * (self.rays[:, 2])).astype(np.float32).reshape(self.h, self.w)
        depth[~hit.reshape(self.h, self.w)] = np.nan
        return np.repeat(img[..., None], 3, axis=2), depth

    def stereo(self, T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        left, depth = self.render(T_wc)
        T_r = T_wc.copy()
        T_r[:3, 3] = T_wc[:3, 3] + T_wc[:3, 0] * self.calib.baseline_m
        right, _ = self.render(T_r)
        return left, right, depth


def street_frames(n: int, width: int = 320, height: int = 240, seed: int = 0,
                  speed_m: float = 0.5, black: tuple[int, ...] = ()) -> tuple[list[Frame],
                                                                              StereoCalib]:
    """In-memory frames of the street; frames listed in ``black`` are blacked out."""
    calib = street_calib(width, height)
    scene = StreetScene(calib, width, height, seed)
    frames = []
    for i, T in enumerate(street_poses(n, speed_m)):
        left, right, depth = scene.stereo(T)
        if i in black:
            left, right = np.zeros_like(left), np.zeros_like(right)
        frames.append(Frame(i, 0.1 * i, left, right, T, depth=depth, reference_pose=T.copy()))
    return frames, calib


def write_street_session(path: Path, n: int, width: int = 160, height: int = 120,
                         seed: int = 0, environment: str = "city") -> Path:
    """A complete session folder in the docs/FORMAT.md layout (no supervisory/tags)."""
    frames, calib = street_frames(n, width, height, seed)
    for f in frames:
        write_rgb_png(path / "image_2" / f"{f.index:06d}.png", f.left)
        write_rgb_png(path / "image_3" / f"{f.index:06d}.png", f.right)
        write_depth_png(path / "depth" / f"{f.index:06d}.png", np.nan_to_num(f.depth, nan=0.0))
    write_calib(path / "calib.txt", calib)
    poses = np.stack([f.pose for f in frames])
    write_poses(path / "poses.txt", poses)
    write_poses(path / "reference_poses.txt", poses)
    write_times(path / "times.txt", np.array([f.timestamp for f in frames]))
    write_json_atomic(path / "meta.json", {
        "environment": environment, "session": path.name, "weather": "clear", "seed": seed,
        "generator_version": "street_scene", "width": width, "height": height, "fps": 10,
        "num_frames": n, "hard_cases": [], "tag_legend": {}, "complete": True})
    return path
