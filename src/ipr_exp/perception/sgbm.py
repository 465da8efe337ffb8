"""Perception function F for the IVOA experiments: OpenCV semi-global block matching.

The paper's model-based stereo estimator was JPP-C; SGBM stands in for it (REFERENCE.md
section 1). F maps a rectified stereo pair to a metric depth image; pixels where SGBM
has no match (occlusions, texture-less regions, failed uniqueness or left-right checks)
are NaN, never a fake depth, so downstream code sees "no estimate" explicitly.
"""

from __future__ import annotations

import math
from typing import Annotated

import cv2
import numpy as np

from ipr_exp.contracts.ranges import TINY, Positive, Range, Size
from ipr_exp.data.calib import StereoCalib

_MODES = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
          "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY, "hh4": cv2.STEREO_SGBM_MODE_HH4}


def auto_num_disparities(fx_baseline: float, min_depth_m: float, width: int) -> int:
    """Disparity search range reaching ``min_depth_m``: a multiple of 16 below the width."""
    n = 16 * math.ceil(fx_baseline / min_depth_m / 16)
    return int(max(16, min(n, 16 * ((width - 1) // 16))))


#: OpenCV's own constraints on SGBM, which it reports only as a C++ assertion
NumDisparities = Annotated[int, Range(0, multiple_of=16,
                                      note="0 = automatic, from the image width")]
BlockSize = Annotated[int, Range(1, 255, odd=True)]
Disp12MaxDiff = Annotated[int, Range(-1, note="-1: no left-right check")]
MinDepth = Annotated[float, Range(TINY, at_most="max_depth_m")]


class SGBMDepth:
    """StereoSGBM with its parameters from config (``conf/perception/sgbm.yaml``).

    ``num_disparities: 0`` derives the range from the calibration so that depths down to
    ``min_depth_m`` are found; P1 and P2 are ``p1/p2 * channels * block_size^2`` as in
    OpenCV's sample. Depths beyond ``max_depth_m`` are invalid (NaN): at sub-pixel
    disparities SGBM's depth is noise.
    """

    def __init__(self, num_disparities: NumDisparities = 0, min_depth_m: MinDepth = 1.0,
                 max_depth_m: Positive = 40.0, block_size: BlockSize = 5, p1: Size = 8,
                 p2: Size = 32, disp12_max_diff: Disp12MaxDiff = 1,
                 uniqueness_ratio: Annotated[int, Range(0, 100)] = 10,
                 speckle_window_size: Size = 100, speckle_range: Size = 2,
                 pre_filter_cap: Size = 63, mode: str = "3way") -> None:
        if num_disparities % 16 or num_disparities < 0:
            raise ValueError(f"sgbm.num_disparities must be 0 (auto) or a positive multiple "
                             f"of 16, got {num_disparities}")
        if block_size % 2 == 0 or block_size < 1:
            raise ValueError(f"sgbm.block_size must be odd, got {block_size}")
        if mode not in _MODES:
            raise ValueError(f"sgbm.mode must be one of {sorted(_MODES)}, got {mode!r}")
        self.num_disparities = int(num_disparities)
        self.min_depth_m, self.max_depth_m = float(min_depth_m), float(max_depth_m)
        self.block_size, self.p1, self.p2 = int(block_size), int(p1), int(p2)
        self.disp12_max_diff, self.uniqueness_ratio = int(disp12_max_diff), int(uniqueness_ratio)
        self.speckle_window_size, self.speckle_range = int(speckle_window_size), int(speckle_range)
        self.pre_filter_cap, self.mode = int(pre_filter_cap), mode
        self._cache: dict[int, cv2.StereoSGBM] = {}

    def matcher(self, num_disparities: int) -> cv2.StereoSGBM:
        if num_disparities not in self._cache:
            area = 3 * self.block_size ** 2
            self._cache[num_disparities] = cv2.StereoSGBM_create(
                minDisparity=0, numDisparities=num_disparities, blockSize=self.block_size,
                P1=self.p1 * area, P2=self.p2 * area, disp12MaxDiff=self.disp12_max_diff,
                uniquenessRatio=self.uniqueness_ratio,
                speckleWindowSize=self.speckle_window_size, speckleRange=self.speckle_range,
                preFilterCap=self.pre_filter_cap, mode=_MODES[self.mode])
        return self._cache[num_disparities]

    def range_for(self, calib: StereoCalib, width: int) -> int:
        if self.num_disparities:
            return self.num_disparities
        return auto_num_disparities(calib.fx * calib.baseline_m, self.min_depth_m, width)

    def disparity(self, left: np.ndarray, right: np.ndarray, num_disparities: int) -> np.ndarray:
        """Float32 disparity in pixels, NaN where SGBM found no valid match."""
        if left.shape != right.shape:
            raise ValueError(f"left and right images differ in size: {left.shape} vs "
                             f"{right.shape}")
        raw = self.matcher(num_disparities).compute(_bgr(left), _bgr(right))
        disp = raw.astype(np.float32) / 16.0
        disp[raw <= 0] = np.nan  # SGBM marks failures with minDisparity - 1 (scaled)
        # A disparity larger than the column would match outside the right image.
        with np.errstate(invalid="ignore"):
            disp[disp > np.arange(disp.shape[1], dtype=np.float32)[None, :]] = np.nan
        return disp

    def __call__(self, left: np.ndarray, right: np.ndarray, calib: StereoCalib) -> np.ndarray:
        """F(left, right): float32 metric depth of the left image, NaN = no estimate."""
        disp = self.disparity(left, right, self.range_for(calib, left.shape[1]))
        depth = calib.disparity_to_depth(disp)
        depth[depth > self.max_depth_m] = np.nan
        return depth.astype(np.float32)


def _bgr(img: np.ndarray) -> np.ndarray:
    img = np.ascontiguousarray(img)
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
