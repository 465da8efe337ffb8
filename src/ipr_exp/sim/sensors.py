"""Depth sensors: ground-truth depth and the noisy supervisory (Kinect/lidar-like) sensor."""

from __future__ import annotations

import cv2
import numpy as np

from .config import SupervisoryConfig


def ground_truth_depth(depth: np.ndarray, far: float) -> np.ndarray:
    """Metric z-depth with background and far-plane pixels set to NaN."""
    out = depth.astype(np.float32, copy=True)
    out[~np.isfinite(out) | (out >= 0.99 * far) | (out <= 0)] = np.nan
    return out


def supervisory_depth(depth: np.ndarray, gid: np.ndarray, albedo_lut: np.ndarray,
                      reflective_lut: np.ndarray, cfg: SupervisoryConfig,
                      rng: np.random.Generator) -> np.ndarray:
    """Corrupt a clean depth image the way an active depth sensor would.

    Range-limited, noise sigma = a + b z^2, no returns on dark or reflective surfaces with
    the configured probabilities, random dropout and flying-pixel removal at edges.
    `albedo_lut`/`reflective_lut` are indexed by geom id + 1 (0 = background)."""
    z = depth.astype(np.float64)
    valid = np.isfinite(z) & (z >= cfg.min_range_m) & (z <= cfg.max_range_m)
    g = gid + 1
    u = rng.random(z.shape)
    dark = albedo_lut[g] < cfg.dark_albedo
    refl = reflective_lut[g]
    drop = (u < cfg.dropout_random)
    u2 = rng.random(z.shape)
    drop |= dark & (u2 < cfg.dropout_dark)
    drop |= refl & (u2 < cfg.dropout_reflective)
    zz = np.where(np.isfinite(z), z, 0.0).astype(np.float32)
    k = np.ones((3, 3), np.uint8)
    spread = cv2.dilate(zz, k) - cv2.erode(zz, k)
    edge = spread > 0.05 * np.maximum(zz, 0.1)
    drop |= edge & (rng.random(z.shape) < cfg.dropout_edges)
    sigma = cfg.noise_a_m + cfg.noise_b_per_m * z * z
    noisy = z + rng.standard_normal(z.shape) * np.where(np.isfinite(sigma), sigma, 0.0)
    ok = valid & ~drop & (noisy >= cfg.min_range_m) & (noisy <= cfg.max_range_m)
    out = np.where(ok, noisy, np.nan)
    return out.astype(np.float32)
