"""Perception function F for the learned-stereo experiments: a GA-Net-like network.

REFERENCE.md section 5: a shared 2D feature net at reduced resolution, a concatenation
cost volume, semi-global guided aggregation (SGA), local guided aggregation (LGA, 5x5x3;
both in perception/guided_aggregation.py) and soft-argmin disparity regression; trained
by smooth-L1 (training/stereo_module.py). "GA-Net-like" means the same structure with
small channel counts.

Deviations, for CPU budgets (docs/STEREO_NET.md): the cost volume and both aggregations
at 1/4 resolution (GA-Net: 1/3, LGA after upsampling to full resolution), one SGA block,
SGA weights shared across cost channels, then a residual stage at 1/2 resolution and an
edge-aware full-resolution refinement (AnyNet / StereoNet) instead of full-resolution
LGA: with the full-resolution cost volume a 2-core CPU gets ~100 optimiser steps per
member in the default budget and the net never left a constant disparity. BatchNorm
follows every convolution as in GA-Net; dropout follows every ReLU (the paper's
modification), with its rate from config, so one class serves the plain net, the
Ensemble members and MC-Dropout.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from ipr_exp.contracts.ranges import Count, DropoutP, NonNegative
from ipr_exp.perception.guided_aggregation import SGA_WEIGHTS, lga, normalise_sga_weights, sga
from ipr_exp.perception.stereo_tensors import check_pair_tensors


def _cbr(cin: int, cout: int, k: int, stride: int, p: float, dilation: int = 1
         ) -> list[nn.Module]:
    """Conv, BatchNorm (as in GA-Net: without it the cost volume's scale drifts and the
    soft-argmin saturates), ReLU, dropout."""
    return [nn.Conv2d(cin, cout, k, stride, dilation * (k // 2), dilation=dilation,
                      bias=False),
            nn.BatchNorm2d(cout), nn.ReLU(inplace=True), nn.Dropout(p)]


def _cbr3(cin: int, cout: int, p: float) -> list[nn.Module]:
    return [nn.Conv3d(cin, cout, 3, 1, 1, bias=False), nn.BatchNorm3d(cout),
            nn.ReLU(inplace=True), nn.Dropout(p)]


class _Residual(nn.Module):
    """Two 3x3 convs with a skip (a ResNet basic block), dilated for context."""

    def __init__(self, c: int, p: float, dilation: int = 1) -> None:
        super().__init__()
        self.body = nn.Sequential(*_cbr(c, c, 3, 1, p, dilation),
                                  nn.Conv2d(c, c, 3, 1, dilation, dilation=dilation,
                                            bias=False),
                                  nn.BatchNorm2d(c))
        self.out = nn.Sequential(nn.ReLU(inplace=True), nn.Dropout(p))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(x + self.body(x))


def _soft_argmin(logits: torch.Tensor, step: float) -> torch.Tensor:
    """(B, D, H, W) matching scores -> (B, 1, H, W) expected disparity, bins ``step`` px."""
    prob = torch.softmax(logits, dim=1)
    disps = torch.arange(logits.shape[1], dtype=prob.dtype, device=prob.device) * step
    return (prob * disps[None, :, None, None]).sum(dim=1, keepdim=True)


def _warp(feat: torch.Tensor, disp: torch.Tensor) -> torch.Tensor:
    """Right-image features sampled at x - disp (bilinear; zero outside the image)."""
    b, _, h, w = feat.shape
    xs = torch.arange(w, dtype=feat.dtype, device=feat.device).view(1, 1, w)
    ys = torch.arange(h, dtype=feat.dtype, device=feat.device).view(1, h, 1)
    gx = 2.0 * (xs - disp[:, 0]) / max(w - 1, 1) - 1.0
    gy = (2.0 * ys / max(h - 1, 1) - 1.0).expand_as(gx)
    return F.grid_sample(feat, torch.stack([gx, gy], dim=-1), mode="bilinear",
                         padding_mode="zeros", align_corners=True)


class GANetLike(nn.Module):
    """GA-Net-like stereo network: rectified RGB pair -> disparity (pixels, full res).

    Coarse to fine, as GA-Net's deep models and AnyNet / StereoNet do on small budgets:

    1. shared 2D features at 1/2 and 1/``downsample`` resolution (conv-BN-ReLU, residual
       blocks);
    2. a concatenation cost volume over ``max_disp / downsample`` shifts, 3D conv-BN
       aggregation, SGA (4 directions, max), LGA (``lga_kernel`` x ``lga_kernel`` x 3) and
       soft-argmin: a coarse disparity;
    3. a residual stage at 1/2 resolution (``half_stage``): right features warped by the
       upsampled coarse disparity, correlated at offsets -2..2, a small 2D net, soft-argmin
       of the offset;
    4. a full-resolution refinement (``refine_channels``; 0 disables it): dilated
       residual blocks on the left image and the upsampled disparity predict a residual
       (StereoNet's edge-aware refinement).

    ``forward(..., all_outputs=True)`` returns every stage's full-resolution disparity,
    coarse first, for deep supervision. ``dropout`` is the rate after every ReLU (0
    disables it), so one class serves the plain net, the Ensemble and MC-Dropout.
    """

    def __init__(self, max_disp: Count = 48, channels: Count = 16, cost_channels: Count = 8,
                 dropout: DropoutP = 0.1, downsample: Count = 4, lga_kernel: Count = 5,
                 min_disparity: NonNegative = 0.25, half_stage: bool = True,
                 refine_channels: Count = 16) -> None:
        super().__init__()
        if downsample not in (2, 4):
            raise ValueError(f"stereo_net.downsample must be 2 or 4, got {downsample}")
        if max_disp % downsample or max_disp <= 0:
            raise ValueError(f"stereo_net.max_disp ({max_disp}) must be a positive multiple "
                             f"of downsample ({downsample})")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"stereo_net.dropout must be in [0, 1), got {dropout}")
        if lga_kernel % 2 == 0:
            raise ValueError(f"stereo_net.lga_kernel must be odd, got {lga_kernel}")
        if refine_channels < 0:
            raise ValueError(f"stereo_net.refine_channels must be >= 0, got {refine_channels}")
        self.hparams_dict: dict[str, Any] = dict(
            max_disp=max_disp, channels=channels, cost_channels=cost_channels,
            dropout=dropout, downsample=downsample, lga_kernel=lga_kernel,
            min_disparity=min_disparity, half_stage=half_stage,
            refine_channels=refine_channels)
        self.max_disp, self.downsample = int(max_disp), int(downsample)
        self.lga_kernel, self.min_disparity = int(lga_kernel), float(min_disparity)
        self.half_stage = bool(half_stage) and downsample == 4
        c, cc, p, r = channels, cost_channels, dropout, refine_channels
        self.feat_half = nn.Sequential(*_cbr(3, c, 5, 2, p), _Residual(c, p))
        self.feat_low = nn.Sequential(
            *(_cbr(c, c, 3, 2, p) if downsample == 4 else []), _Residual(c, p),
            _Residual(c, p), nn.Conv2d(c, c, 3, 1, 1))
        self.cost_in = nn.Sequential(*_cbr3(2 * c, cc, p), *_cbr3(cc, cc, p))
        # guidance branches: SGA and LGA weights from the left features and the image
        self.guide_sga = nn.Sequential(*_cbr(c + 3, c, 3, 1, p),
                                       nn.Conv2d(c, 4 * SGA_WEIGHTS, 3, 1, 1))
        self.cost_out = nn.Sequential(*_cbr3(cc, cc, p), nn.Conv3d(cc, 1, 3, 1, 1))
        self.guide_lga = nn.Sequential(*_cbr(c + 3, c, 3, 1, p),
                                       nn.Conv2d(c, 3 * lga_kernel ** 2, 3, 1, 1))
        if self.half_stage:
            self.half_out = nn.Conv2d(c, c, 3, 1, 1)
            self.half_net = nn.Sequential(*_cbr(5 + c + 1, 2 * c, 3, 1, p),
                                          _Residual(2 * c, p), _Residual(2 * c, p, 2),
                                          nn.Conv2d(2 * c, 5, 3, 1, 1))
        self.refine = nn.Sequential(
            *_cbr(4, r, 3, 1, p), _Residual(r, p, 1), _Residual(r, p, 2), _Residual(r, p, 4),
            _Residual(r, p, 1), nn.Conv2d(r, 1, 3, 1, 1)) if r else None

    def cost_volume(self, fl: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        """Concatenation volume (B, 2C, D/ds, H, W); zero where the shift leaves the image."""
        b, c, h, w = fl.shape
        nd = self.max_disp // self.downsample
        vol = fl.new_zeros(b, 2 * c, nd, h, w)
        for d in range(nd):
            vol[:, :c, d, :, d:] = fl[:, :, :, d:]
            vol[:, c:, d, :, d:] = fr[:, :, :, :w - d] if d else fr
        return vol

    def _half_residual(self, coarse: torch.Tensor, hl: torch.Tensor,
                       hr: torch.Tensor) -> torch.Tensor:
        """Stage 3: coarse full-res-px disparity at 1/ds -> refined, at 1/2 resolution."""
        gl, gr = self.half_out(hl), self.half_out(hr)
        d2 = F.interpolate(coarse, size=gl.shape[-2:], mode="bilinear",
                           align_corners=False) / 2.0  # in half-resolution pixels
        cors = [(gl * _warp(gr, d2 + o)).mean(dim=1, keepdim=True) for o in (-2, -1, 0, 1, 2)]
        logits = self.half_net(torch.cat([*cors, gl, d2 / (self.max_disp / 2.0)], dim=1))
        offset = _soft_argmin(logits, 1.0) - 2.0
        return 2.0 * (d2 + offset)

    def forward(self, left: torch.Tensor, right: torch.Tensor,
                all_outputs: bool = False) -> torch.Tensor | list[torch.Tensor]:
        """(B,3,H,W) float images in [-0.5, 0.5] -> (B,H,W) disparity in pixels."""
        check_pair_tensors(left, right)
        # standard NCHW layout: images permuted from HWC arrays arrive channels-last, and
        # the convolutions would keep that (slower) layout
        left, right = left.contiguous(), right.contiguous()
        h, w = left.shape[-2:]
        m = self.downsample
        ph, pw = (-h) % m, (-w) % m
        if ph or pw:  # pad to a multiple of the downsampling, crop the output back
            left = F.pad(left, (0, pw, 0, ph), mode="replicate")
            right = F.pad(right, (0, pw, 0, ph), mode="replicate")
        size = left.shape[-2:]
        hl, hr = self.feat_half(left), self.feat_half(right)
        fl, fr = self.feat_low(hl), self.feat_low(hr)
        vol = self.cost_in(self.cost_volume(fl, fr))
        guide = torch.cat([fl, F.interpolate(left, size=fl.shape[-2:], mode="bilinear",
                                             align_corners=False)], dim=1)
        vol = sga(vol, normalise_sga_weights(self.guide_sga(guide)))
        score = lga(self.cost_out(vol)[:, 0], self.guide_lga(guide), self.lga_kernel)
        disp = _soft_argmin(score, float(m))  # (B,1,h/ds,w/ds), full-resolution pixels
        outs = [F.interpolate(disp, size=size, mode="bilinear", align_corners=False)]
        if self.half_stage:
            disp = self._half_residual(disp, hl, hr)
            outs.append(F.interpolate(disp, size=size, mode="bilinear", align_corners=False))
        if self.refine is not None:
            up = outs[-1]
            res = self.refine(torch.cat([left, up / self.max_disp], 1))
            outs.append((up + res).clamp(0.0, self.max_disp - 1.0))  # the net's range
        outs = [o[:, 0, :h, :w] for o in outs]
        return outs if all_outputs else outs[-1]

    def dropout_modules(self) -> list[nn.Dropout]:
        return [m for m in self.modules() if isinstance(m, nn.Dropout)]
