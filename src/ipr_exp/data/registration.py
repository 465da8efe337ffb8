"""Cross-sensor depth registration: re-express a supervisory depth image in the left camera.

Implements the paper's registration equation
``p_cam ~ K_cam * T_cam_sup * (d * K_sup^-1 * [u, v, 1]^T)``: every valid supervisory pixel is
back-projected, moved into the left camera frame and re-projected; when several points land
on one target pixel the nearest wins (z-buffer), which is what a physical sensor would see.
Pixel (u, v) has its centre at integer coordinates (OpenCV convention).
"""

from __future__ import annotations

import numpy as np

MIN_DEPTH_M = 1e-6
"""Points with camera depth at or below this are behind (or on) the camera and dropped."""


def backproject_depth(depth: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Back-project valid (finite, > 0) depth pixels to 3-D points in the sensor frame.

    Returns ``(points (N,3) float64, flat pixel indices (N,))`` so callers can map back.
    """
    depth = np.asarray(depth, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be HxW, got shape {depth.shape}")
    flat = np.flatnonzero(np.isfinite(depth) & (depth > 0))
    v, u = np.divmod(flat, depth.shape[1])
    z = depth.reshape(-1)[flat]
    x = (u - K[0, 2] - K[0, 1] * (v - K[1, 2]) / K[1, 1]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    return np.stack([x, y, z], axis=1), flat


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a 4x4 rigid transform to (N,3) points."""
    T = np.asarray(T, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    return pts @ T[:3, :3].T + T[:3, 3]


def project_points(K: np.ndarray, T: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (N,3) points given in a source frame through camera ``K`` after ``T``
    (4x4, source -> camera). Returns ``(uv (N,2), z (N,))``; uv is NaN where z <= 0."""
    K = np.asarray(K, dtype=np.float64)
    p = transform_points(T, pts)
    z = p[:, 2]
    uv = np.full((p.shape[0], 2), np.nan)
    front = z > MIN_DEPTH_M
    q = p[front] @ K.T
    uv[front] = q[:, :2] / q[:, 2:3]
    return uv, z


def register_depth(
    depth_sup: np.ndarray,
    K_sup: np.ndarray,
    T_cam_sup: np.ndarray,
    K_cam: np.ndarray,
    out_size: tuple[int, int],
) -> np.ndarray:
    """Register a supervisory depth image (metres, NaN invalid) into the left camera.

    ``T_cam_sup`` (4x4) takes supervisory-frame points into the camera frame; ``out_size`` is
    (width, height). Returns HxW float32 camera depth, NaN where no point lands. Points behind
    the camera or outside the image are dropped; the nearest point wins per pixel.
    """
    width, height = (int(v) for v in out_size)
    if width <= 0 or height <= 0:
        raise ValueError(f"out_size must be positive (width, height), got {out_size}")
    pts, _ = backproject_depth(depth_sup, K_sup)
    uv, z = project_points(K_cam, T_cam_sup, pts)
    out = np.full(height * width, np.inf)
    front = z > MIN_DEPTH_M
    # floor(x + 0.5): nearest pixel centre, consistent for negative coordinates too.
    iu = np.floor(uv[front, 0] + 0.5)
    iv = np.floor(uv[front, 1] + 0.5)
    zf = z[front]
    inside = (iu >= 0) & (iu < width) & (iv >= 0) & (iv < height)
    idx = iv[inside].astype(np.int64) * width + iu[inside].astype(np.int64)
    zf = zf[inside]
    if idx.size:
        # Sort by (pixel, depth); the first entry of each pixel run is the nearest point.
        order = np.lexsort((zf, idx))
        idx_s, z_s = idx[order], zf[order]
        first = np.ones(idx_s.size, dtype=bool)
        first[1:] = idx_s[1:] != idx_s[:-1]
        out[idx_s[first]] = z_s[first]
    out[~np.isfinite(out)] = np.nan
    return out.reshape(height, width).astype(np.float32)
