"""Stereo pairs into the tensors the learned perception function F takes, and its
disparity out to depth, failing clearly on inputs the net cannot use.

Kept apart from the net so that the baselines and the experiments check and convert
inputs the same way the net does, without importing the architecture.
"""

from __future__ import annotations

import numpy as np
import torch


class StereoInputError(ValueError):
    """An input the stereo net cannot use: mismatched sizes, NaN, wrong channels."""


def check_pair_tensors(left: torch.Tensor, right: torch.Tensor) -> None:
    """Fail clearly on an image pair the net cannot use."""
    if left.shape != right.shape:
        raise StereoInputError(
            f"stereo pair sizes differ: left {tuple(left.shape)} vs right {tuple(right.shape)}"
            " (both images of a rectified pair must have the same size)")
    if left.dim() != 4 or left.shape[1] != 3:
        raise StereoInputError(f"stereo net expects (B, 3, H, W) images, got "
                               f"{tuple(left.shape)}")
    if not (torch.isfinite(left).all() and torch.isfinite(right).all()):
        raise StereoInputError("stereo pair contains NaN or inf pixels")


def images_to_tensor(img: np.ndarray) -> torch.Tensor:
    """uint8 (H,W,3) or (N,H,W,3) RGB -> float (N,3,H,W) in [-0.5, 0.5]."""
    a = np.asarray(img)
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[-1] != 3:
        raise StereoInputError(f"expected RGB images (H, W, 3), got shape {np.shape(img)}")
    t = torch.from_numpy(np.ascontiguousarray(a)).permute(0, 3, 1, 2).float()
    return t / 255.0 - 0.5


def check_disparity(disp: np.ndarray | torch.Tensor, what: str = "disparity") -> None:
    """An estimated disparity must be finite everywhere: NaN means the net diverged."""
    finite = torch.isfinite(disp) if isinstance(disp, torch.Tensor) else np.isfinite(disp)
    bad = int((~finite).sum())
    if bad:
        total = int(np.prod(tuple(finite.shape)))
        raise StereoInputError(
            f"{what} has {bad} NaN/inf pixels of {total} (the stereo net diverged or was fed "
            "NaN; a learned net always estimates)")


def disparity_to_depth(disp: torch.Tensor, fx_baseline: float,
                       min_disparity: float = 0.25) -> torch.Tensor:
    """Depth = fx b / d, with d clamped at ``min_disparity`` (the far limit)."""
    check_disparity(disp)
    return fx_baseline / disp.clamp(min=min_disparity)
