"""I_F for the learned stereo net: a small fully convolutional per-pixel error predictor.

IPr(F) = I_F maps F's inputs to a predicted error distribution of F's output; here a
zero-mean Gaussian per pixel of F's depth image. Inputs (our choice): the left image
and F's estimated disparity. The image carries what makes stereo fail (texture-less
walls, reflections, thin structures, occlusion edges); the disparity tells how far the
pixel is, and depth errors grow with distance for the same disparity error.

Parameterisation (the paper's advice, "parametrize the error distribution ... such that
it simplifies the learning task"): the net predicts log sigma_d, a disparity-space
spread, and the depth spread follows by first-order propagation through z = f b / d,
sigma_z = sigma_d z / d (+ a floor ``min_sigma_m``). The net then only has to learn where
matching is hard, not the quadratic growth of depth error with range.

Trained by NLL against errors from the cross-sensor labeler (F's depth minus the
supervisory sensor's registered depth), never against ground truth.
IPr-Ensemble: several of these nets from different seeds, Gaussians averaged as a mixture.
"""

from __future__ import annotations

from typing import Any

import lightning as L  # noqa: N812
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from ipr_exp.components import import_object
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.contracts.mixture import mixture_moments
from ipr_exp.contracts.ranges import Count, NonNegative, Positive


class PixelIntrospectionNet(nn.Module):
    """(left image, F's disparity, F's depth) -> per-pixel sigma of F's depth error (m)."""

    def __init__(self, channels: Count = 8, max_disp: Count = 48, min_sigma_m: Positive = 0.02,
                 max_log_sigma: NonNegative = 6.0) -> None:
        super().__init__()
        if channels < 1 or max_disp < 1 or min_sigma_m <= 0:
            raise ValueError("pixel_net: channels, max_disp and min_sigma_m must be positive")
        self.hparams_dict: dict[str, Any] = dict(channels=channels, max_disp=max_disp,
                                                 min_sigma_m=min_sigma_m,
                                                 max_log_sigma=max_log_sigma)
        self.max_disp, self.min_sigma_m = float(max_disp), float(min_sigma_m)
        self.max_log_sigma = float(max_log_sigma)
        c = channels
        self.stem = nn.Sequential(nn.Conv2d(4, c, 3, 1, 1), nn.ReLU(inplace=True))
        self.down = nn.Sequential(
            nn.Conv2d(c, 2 * c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(2 * c, 2 * c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(2 * c, 2 * c, 3, 1, 2, dilation=2), nn.ReLU(inplace=True))
        # the head's first layer, split: a conv on the full-resolution stem plus a 1x1 on
        # the context branch *before* upsampling (c channels cross full resolution, not
        # 2c, and no 3c concatenation is built: half the peak memory of a plain U-Net head)
        self.head_full = nn.Conv2d(c, c, 3, 1, 1)
        self.head_context = nn.Conv2d(2 * c, c, 1)
        self.head = nn.Sequential(nn.ReLU(inplace=True), nn.Conv2d(c, 1, 1))

    def log_sigma_disp(self, left: torch.Tensor, disparity: torch.Tensor) -> torch.Tensor:
        x = torch.cat([left, (disparity / self.max_disp)[:, None]], dim=1)
        s = self.stem(x)
        del x
        coarse = self.head_context(self.down(s))
        factor = s.shape[-2] // coarse.shape[-2]
        if (not torch.is_grad_enabled() and factor * coarse.shape[-2] == s.shape[-2]
                and factor * coarse.shape[-1] == s.shape[-1]):
            out = self._head_by_rows(s, coarse, factor)
        else:
            # at most two full-resolution maps alive at once (s and h, then h and ctx)
            h = self.head_full(s)
            size = s.shape[-2:]
            del s
            h.add_(F.interpolate(coarse, size=size, mode="bilinear", align_corners=False))
            del coarse
            out = self.head(h)[:, 0]
        return out.clamp(-self.max_log_sigma, self.max_log_sigma)

    #: output rows per band of the inference head (a multiple of the context's stride)
    HEAD_ROWS = 32

    def _head_by_rows(self, s: torch.Tensor, coarse: torch.Tensor, factor: int
                      ) -> torch.Tensor:
        """The head in bands of rows, at inference: the whole-image head's values (each
        band's conv sees its neighbour rows, each band's upsampling the coarse rows around
        it at the same sampling positions; the conv's summation order may differ with the
        band's shape, by one float rounding at most), with one full-resolution map (the
        stem's) alive instead of three: I_F's memory is the lever of its compute-cost
        ratio."""
        n, _, height, _ = s.shape
        out = s.new_empty((n, 1, height, s.shape[-1]))
        step = max(factor, self.HEAD_ROWS // factor * factor)
        for r0 in range(0, height, step):
            r1 = min(r0 + step, height)
            lo, hi = max(r0 - 1, 0), min(r1 + 1, height)
            piece = F.pad(s[:, :, lo:hi], (0, 0, int(r0 == 0), int(r1 == height)))
            h = F.conv2d(piece, self.head_full.weight, self.head_full.bias, padding=(0, 1))
            c0, c1 = max(r0 // factor - 1, 0), min(-(-r1 // factor) + 1, coarse.shape[-2])
            ctx = F.interpolate(coarse[:, :, c0:c1], size=((c1 - c0) * factor, s.shape[-1]),
                                mode="bilinear", align_corners=False)
            h.add_(ctx[:, :, r0 - c0 * factor:r1 - c0 * factor])
            out[:, :, r0:r1] = self.head(h)
        return out[:, 0]

    def forward(self, left: torch.Tensor, disparity: torch.Tensor,
                depth: torch.Tensor) -> torch.Tensor:
        """sigma of the depth error (B, H, W), metres."""
        if left.shape[-2:] != disparity.shape[-2:] or disparity.shape != depth.shape:
            raise ValueError(f"pixel_net: image {tuple(left.shape)}, disparity "
                             f"{tuple(disparity.shape)} and depth {tuple(depth.shape)} differ")
        log_sigma = self.log_sigma_disp(left, disparity)
        scale = depth / disparity.clamp(min=1e-3)  # dz/dd = z / d
        if torch.is_grad_enabled():
            return self.min_sigma_m + torch.exp(log_sigma) * scale
        # inference: the same values, in place (no graph to keep the intermediates for)
        return log_sigma.exp_().mul_(scale).add_(self.min_sigma_m)


def ensemble_gaussian(sigmas: torch.Tensor) -> torch.Tensor:
    """IPr-Ensemble: average of zero-mean Gaussians as one Gaussian (sqrt of mean var)."""
    _, var_of_means = mixture_moments(torch.zeros_like(sigmas))
    return torch.sqrt(sigmas.pow(2).mean(dim=0) + var_of_means)


class PixelNetModule(L.LightningModule):
    """NLL of the cross-sensor error under the predicted Gaussian, on labelled pixels;
    ``architecture``: the net's class as a dotted path (the config's ``_target_``)."""

    def __init__(self, net_kwargs: dict[str, Any], lr: float = 2e-3,
                 architecture: str = "ipr_exp.introspection.pixel_net.PixelIntrospectionNet",
                 log_prefix: str = "pixel_net") -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["log_prefix"])  # same params for every member
        self.net = import_object(architecture)(**net_kwargs)
        self.lr, self.log_prefix = float(lr), log_prefix

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        sigma = self.net(batch["left"], batch["disparity"], batch["depth"])
        err = batch["error"]
        valid = torch.isfinite(err)
        if not valid.any():
            loss = sigma.sum() * 0.0
        else:
            loss = Gaussian(sigma[valid]).nll(err[valid]).mean()
        self.log(f"{self.log_prefix}/train_nll", loss, on_step=False, on_epoch=True,
                 batch_size=err.shape[0], sync_dist=True)
        return loss

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.parameters(), lr=self.lr)
