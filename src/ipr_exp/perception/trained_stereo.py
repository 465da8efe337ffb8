"""A trained GA-Net-like net as the perception function F, behind the two interfaces
the experiments call: metric depth (:class:`StereoNetDepth`) and SGBM's disparity
interface (:class:`TrainedStereoNet`), so the learned net is measured like SGBM.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ipr_exp.data.calib import StereoCalib
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_net_loading import load_stereo_net
from ipr_exp.perception.stereo_tensors import (
    StereoInputError,
    disparity_to_depth,
    images_to_tensor,
)


class StereoNetDepth:
    """F: rectified stereo pair -> metric depth, wrapping one trained :class:`GANetLike`."""

    def __init__(self, net: GANetLike, device: str | torch.device = "cpu") -> None:
        self.net = net.to(device).eval()
        self.device = torch.device(device)

    @torch.no_grad()
    def depth(self, left: np.ndarray, right: np.ndarray, calib: StereoCalib) -> np.ndarray:
        if np.shape(left) != np.shape(right):
            raise StereoInputError(f"stereo pair sizes differ: left {np.shape(left)} vs "
                                   f"right {np.shape(right)}")
        lt, rt = images_to_tensor(left).to(self.device), images_to_tensor(right).to(self.device)
        disp = self.net(lt, rt)
        d = disparity_to_depth(disp, calib.fx * calib.baseline_m, self.net.min_disparity)
        return d[0].cpu().numpy().astype(np.float32)


class TrainedStereoNet:
    """A trained GA-Net-like checkpoint behind SGBM's disparity interface.

    ``experiment=stereo_accuracy`` measures any perception function that offers
    ``range_for`` and ``disparity``; this lets it measure the learned net (by default the
    first Ensemble member, which is also the net that IPr introspects).
    """

    def __init__(self, checkpoint: str, device: str = "cpu") -> None:
        self.net = load_stereo_net(Path(checkpoint)).to(device).eval()
        self.device = torch.device(device)

    def range_for(self, calib: StereoCalib, width: int) -> int:
        """The net's disparity range is fixed by its architecture."""
        return int(self.net.max_disp)

    @torch.no_grad()
    def disparity(self, left: np.ndarray, right: np.ndarray,
                  num_disparities: int | None = None) -> np.ndarray:
        """Disparity in pixels, NaN where the net's estimate is below its minimum."""
        if np.shape(left) != np.shape(right):
            raise StereoInputError(f"stereo pair sizes differ: left {np.shape(left)} vs "
                                   f"right {np.shape(right)}")
        disp = self.net(images_to_tensor(left).to(self.device),
                        images_to_tensor(right).to(self.device))[0].cpu().numpy()
        return np.where(disp > self.net.min_disparity, disp, np.nan).astype(np.float32)
