"""Sparse per-feature error values -> dense cost map by Gaussian-process regression.

Closed form (fixed squared-exponential kernel, no hyper-parameter fitting, zero prior mean),
so the latent variance is available without the observation noise: the uncertainty mask
keeps only pixels whose latent variance is well below the prior variance.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ipr_exp.contracts.ranges import Count, NonNegative, Positive

# The original IV-SLAM's GP (REFERENCE.md section 3), fixed: on a 0-255 scale, pixels at
# REFERENCE_WIDTH; the length scale and the mask's variance threshold are settings
# (``conf/labeler/spatiotemporal.yaml``), as small images need them changed.
SIGNAL_STD = 80.0
NOISE_STD = 20.0
BIN_PX = 40.0
STRIDE_PX = 20.0
REFERENCE_WIDTH = 960


class CostmapGP:
    """GP settings of the original IV-SLAM (0-255 scale, pixels at ``reference_width``),
    scaled to the image width it is applied to."""

    def __init__(self, signal_std: Positive = SIGNAL_STD, length_scale_px: Positive = 100.0,
                 noise_std: Positive = NOISE_STD, bin_px: Positive = BIN_PX,
                 stride_px: Positive = STRIDE_PX, var_threshold: NonNegative = 50.0,
                 reference_width: Count = REFERENCE_WIDTH) -> None:
        self.signal_std = signal_std
        self.length_scale_px = length_scale_px
        self.noise_std = noise_std
        self.bin_px = bin_px
        self.stride_px = stride_px
        self.var_threshold = var_threshold
        self.reference_width = reference_width

    def _kernel(self, a: np.ndarray, b: np.ndarray, ell: float) -> np.ndarray:
        d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return self.signal_std ** 2 * np.exp(-0.5 * d2 / ell ** 2)

    def fit_predict(self, uv: np.ndarray, values: np.ndarray,
                    shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Cost map in [0, 1] (float32, ``shape``) and its mask (bool) from values in [0, 1]
        at pixels ``uv``; predicted on bins at a fixed stride, then resized to the image."""
        h, w = shape
        scale = w / self.reference_width
        ell = self.length_scale_px * scale
        stride = max(self.stride_px * scale, 1.0)
        half = self.bin_px * scale / 2
        xs = np.arange(half, max(w - half, half) + 1e-9, stride)
        ys = np.arange(half, max(h - half, half) + 1e-9, stride)
        gx, gy = np.meshgrid(xs, ys)
        centers = np.stack([gx.ravel(), gy.ravel()], axis=1)
        uv = np.asarray(uv, float).reshape(-1, 2)
        y = 255.0 * np.clip(np.asarray(values, float).reshape(-1), 0, 1)
        if len(uv) == 0:
            mean = np.zeros(len(centers))
            var = np.full(len(centers), self.signal_std ** 2)
        else:
            Kxx = self._kernel(uv, uv, ell) + self.noise_std ** 2 * np.eye(len(uv))
            Ksx = self._kernel(centers, uv, ell)
            cf = cho_factor(Kxx, lower=True)
            mean = Ksx @ cho_solve(cf, y)
            var = self.signal_std ** 2 - np.einsum("ij,ji->i", Ksx, cho_solve(cf, Ksx.T))
        grid_mean = (mean / 255.0).reshape(len(ys), len(xs)).astype(np.float32)
        grid_var = var.reshape(len(ys), len(xs)).astype(np.float32)
        cost = np.clip(cv2.resize(grid_mean, (w, h), interpolation=cv2.INTER_LINEAR), 0, 1)
        var_img = cv2.resize(grid_var, (w, h), interpolation=cv2.INTER_LINEAR)
        return cost, var_img < self.var_threshold


def paint_sparse(uv: np.ndarray, values: np.ndarray, shape: tuple[int, int],
                 radius_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Cost map and mask that keep each feature's own value: a disk of ``radius_px`` around
    every feature holds its value (the mean where disks overlap), the mask is the disks'
    union. The alternative to the GP where the features are too sparse for its length scale
    to separate neighbours (at 320 px the default GP's 50 px scale spreads one value over
    a tenth of the image, so the net cannot learn which feature *within* a region is bad)."""
    h, w = shape
    acc = np.zeros((h, w), np.float32)
    cnt = np.zeros((h, w), np.float32)
    r = max(int(round(radius_px)), 0)
    dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
    disk = (dx * dx + dy * dy <= r * r + 1e-9)
    uv = np.asarray(uv, float).reshape(-1, 2)
    vals = np.clip(np.asarray(values, float).reshape(-1), 0.0, 1.0)
    for (u, v), val in zip(np.rint(uv).astype(int), vals, strict=True):
        if not (0 <= u < w and 0 <= v < h):
            continue
        y0, y1, x0, x1 = max(v - r, 0), min(v + r + 1, h), max(u - r, 0), min(u + r + 1, w)
        m = disk[y0 - (v - r):y1 - (v - r), x0 - (u - r):x1 - (u - r)]
        acc[y0:y1, x0:x1] += np.float32(val) * m
        cnt[y0:y1, x0:x1] += m
    mask = cnt > 0
    cost = np.where(mask, acc / np.maximum(cnt, 1.0), 0.0).astype(np.float32)
    return cost, mask
