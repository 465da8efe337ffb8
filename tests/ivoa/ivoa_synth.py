"""A tiny ray-cast stereo world for the IVOA tests: a textured road plus boxes.

Independent of the MuJoCo simulator on purpose: unit tests need exact geometry (a flat
ground plane at the camera height, boxes of known size) and must run in milliseconds.
Textures are functions of world coordinates, so left and right views agree. Two hard
cases are tagged like the simulator does: image-space ``glare`` (bit 0, saturated
blob) and ``textureless_walls`` (bit 1, a uniformly coloured box).
"""

from __future__ import annotations

from dataclasses import dataclass, field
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

CAM_H = 1.6
LEGEND = {"0": "glare", "1": "textureless_walls"}


@dataclass
class Box:
    """Axis-aligned box on the ground in the left-camera frame (x right, z forward)."""

    x0: float
    x1: float
    z0: float
    z1: float
    height: float
    colour: tuple[float, float, float] = (0.8, 0.3, 0.2)
    textured: bool = True


@dataclass
class Scene:
    boxes: list[Box] = field(default_factory=list)
    glare: tuple[int, int, int] | None = None  # (u, v, radius) in px, image space
    seed: int = 0


def intrinsics(w: int, h: int, fovy_deg: float = 60.0) -> np.ndarray:
    f = (h / 2) / np.tan(np.deg2rad(fovy_deg) / 2)
    return np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])


def _noise(a: np.ndarray, b: np.ndarray, seed: int, scale: float) -> np.ndarray:
    """Value noise on a lattice of ``scale`` metres, bilinear, three octaves."""
    rng = np.random.default_rng(seed)
    table = rng.random((512, 512))
    out = np.zeros_like(a)
    for octave, weight in ((1, 0.5), (2, 0.3), (4, 0.2)):
        x, y = a * octave / scale, b * octave / scale
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = x - x0, y - y0
        i, j = x0.astype(np.int64) % 512, y0.astype(np.int64) % 512
        i1, j1 = (i + 1) % 512, (j + 1) % 512
        v = (table[i, j] * (1 - fx) * (1 - fy) + table[i1, j] * fx * (1 - fy)
             + table[i, j1] * (1 - fx) * fy + table[i1, j1] * fx * fy)
        out += weight * v
    return out


def render(scene: Scene, K: np.ndarray, w: int, h: int, cam_x: float = 0.0
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rgb uint8, depth float32 with NaN for sky, tags uint16) from camera at x=cam_x."""
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    dx, dy = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    t = np.full((h, w), np.inf)
    kind = np.full((h, w), -1)  # -1 sky, 0 ground, 1+ box index
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dy > 1e-9, CAM_H / dy, np.inf)
    t, kind = np.where(tg < t, tg, t), np.where(tg < t, 0, kind)
    for k, b in enumerate(scene.boxes):
        with np.errstate(divide="ignore", invalid="ignore"):
            tx0, tx1 = (b.x0 - cam_x) / dx, (b.x1 - cam_x) / dx
            ty0, ty1 = (CAM_H - b.height) / dy, CAM_H / dy
        tmin = np.maximum.reduce([np.minimum(tx0, tx1), np.minimum(ty0, ty1),
                                  np.full_like(dx, b.z0)])
        tmax = np.minimum.reduce([np.maximum(tx0, tx1), np.maximum(ty0, ty1),
                                  np.full_like(dx, b.z1)])
        hit = (tmax >= tmin) & (tmin > 0) & (tmin < t)
        t = np.where(hit, tmin, t)
        kind = np.where(hit, k + 1, kind)
    X, Y, Z = cam_x + dx * t, dy * t, t
    rgb = np.zeros((h, w, 3))
    sky = kind < 0
    rgb[sky] = np.array([0.55, 0.7, 0.9]) * (0.9 + 0.1 * (v[sky, None] / h))
    ground = kind == 0
    g = _noise(X[ground], Z[ground], scene.seed, 0.15)
    rgb[ground] = np.array([0.45, 0.45, 0.45]) * (0.4 + 1.2 * g[:, None])
    tags = np.zeros((h, w), np.uint16)
    for k, b in enumerate(scene.boxes):
        m = kind == k + 1
        if not m.any():
            continue
        if b.textured:
            n = _noise(X[m] + Z[m], Y[m], scene.seed + 1 + k, 0.1)
            rgb[m] = np.array(b.colour) * (0.4 + 1.2 * n[:, None])
        else:
            rgb[m] = np.array(b.colour)
            tags[m] |= 1 << 1
    if scene.glare is not None:
        gu, gv, r = scene.glare
        blob = (u - gu) ** 2 + (v - gv) ** 2 <= r ** 2
        rgb[blob] = 1.0
        tags[blob] |= 1 << 0
    depth = np.where(np.isfinite(t), Z, np.nan).astype(np.float32)
    img = (np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)
    return img, depth, tags


def stereo(scene: Scene, w: int, h: int, baseline: float = 0.5
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(left, right, depth, tags, K)."""
    K = intrinsics(w, h)
    left, depth, tags = render(scene, K, w, h, 0.0)
    right, _, _ = render(scene, K, w, h, baseline)
    return left, right, depth, tags, K


def random_scene(rng: np.random.Generator, hard: bool) -> Scene:
    boxes = []
    for _ in range(int(rng.integers(2, 5))):
        x = rng.uniform(-4, 3)
        z = rng.uniform(3, 12)
        boxes.append(Box(x, x + rng.uniform(0.6, 1.5), z, z + rng.uniform(0.5, 1.5),
                         rng.uniform(0.5, 2.0), tuple(rng.uniform(0.2, 0.9, 3)),
                         textured=not (hard and rng.random() < 0.5)))
    glare = None
    if hard and rng.random() < 0.6:
        glare = (int(rng.uniform(0.2, 0.8) * 100), int(rng.uniform(0.4, 0.8) * 100), 0)
    return Scene(boxes=boxes, glare=glare, seed=int(rng.integers(1 << 30)))


def write_session(path: Path, n: int = 4, w: int = 96, h: int = 72, seed: int = 0,
                  hard: bool = True, environment: str | None = None) -> Path:
    """A sim-format session (docs/FORMAT.md) of random box scenes."""
    rng = np.random.default_rng(seed)
    K = intrinsics(w, h)
    baseline = 0.5
    for i in range(n):
        scene = random_scene(rng, hard)
        if scene.glare is not None:
            scene.glare = (int(scene.glare[0] * w / 100), int(scene.glare[1] * h / 100),
                           max(3, w // 10))
        left, right, depth, tags, _ = stereo(scene, w, h, baseline)
        sup = depth + rng.normal(0, 0.02, depth.shape).astype(np.float32)
        sup[rng.random(depth.shape) < 0.02] = np.nan
        sup[depth > 30] = np.nan
        write_rgb_png(path / "image_2" / f"{i:06d}.png", left)
        write_rgb_png(path / "image_3" / f"{i:06d}.png", right)
        write_depth_png(path / "depth" / f"{i:06d}.png", depth)
        write_depth_png(path / "supervisory" / f"{i:06d}.png", sup)
        write_tags_png(path / "tags" / f"{i:06d}.png", tags)
    write_calib(path / "calib.txt", StereoCalib(K=K, baseline_m=baseline))
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, 2, 3] = np.arange(n) * 0.5
    write_poses(path / "poses.txt", poses)
    write_times(path / "times.txt", np.arange(n) * 0.1)
    write_json_atomic(path / "meta.json", {
        "environment": environment or path.parent.name, "session": path.name,
        "weather": "clear", "seed": seed, "generator_version": "ivoa-test", "width": w,
        "height": h, "fps": 10, "num_frames": n, "hard_cases": list(LEGEND.values()),
        "tag_legend": LEGEND, "complete": True, "camera_height_m": CAM_H,
    })
    return path


def write_dataset(root: Path, n: int = 4, w: int = 96, h: int = 72) -> Path:
    """city/s000..s002 and neighborhood/s000: the split layout of the fast profile."""
    for k in range(3):
        write_session(root / "city" / f"s{k:03d}", n, w, h, seed=k)
    write_session(root / "neighborhood" / "s000", n, w, h, seed=100)
    return root
