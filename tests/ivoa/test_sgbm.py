"""SGBM on a synthetic textured stereo pair with known disparity."""

from __future__ import annotations

import numpy as np
import pytest
from ivoa_synth import Box, Scene, stereo

from ipr_exp.data import StereoCalib
from ipr_exp.perception.sgbm import SGBMDepth, auto_num_disparities


def test_sgbm_textured_pair_bad2_small() -> None:
    w, h = 160, 120
    left, right, depth, _, K = stereo(Scene(boxes=[Box(-1, 0.5, 5, 6, 1.0)], seed=3), w, h)
    calib = StereoCalib(K=K, baseline_m=0.5)
    sgbm = SGBMDepth(min_depth_m=1.0)
    nd = sgbm.range_for(calib, w)
    assert nd % 16 == 0 and nd * 1.0 >= calib.fx * 0.5 / 1.0 - 16
    disp = sgbm.disparity(left, right, nd)
    gt = calib.depth_to_disparity(depth)
    usable = np.isfinite(gt) & (gt < nd) & (np.arange(w)[None, :] >= nd)
    valid = usable & np.isfinite(disp)
    assert valid.sum() > 0.6 * usable.sum()
    assert (np.abs(disp - gt)[valid] > 2).mean() < 0.05
    est = sgbm(left, right, calib)
    assert est.dtype == np.float32 and np.isnan(est).any()       # sky: explicit NaN
    assert np.nanmin(est) > 0


def test_sgbm_config_errors() -> None:
    with pytest.raises(ValueError, match="multiple of 16"):
        SGBMDepth(num_disparities=20)
    with pytest.raises(ValueError, match="odd"):
        SGBMDepth(block_size=4)
    with pytest.raises(ValueError, match="differ in size"):
        SGBMDepth().disparity(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 9, 3), np.uint8), 16)
    assert auto_num_disparities(52.0, 1.0, 160) == 64
    assert auto_num_disparities(5000.0, 1.0, 100) == 96
