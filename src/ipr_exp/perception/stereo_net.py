"""Perception function F for the learned-stereo experiments: a GA-Net-like network.

REFERENCE.md section 5: a shared 2D feature net at reduced resolution, a concatenation
cost volume, semi-global guided aggregation (SGA, 4 directions combined by max, weights
L1-normalised and predicted by a guidance branch), trilinear upsampling, local guided
aggregation (LGA, 5x5x3) and soft-argmin disparity regression; smooth-L1 loss.
"GA-Net-like" means the same structure with small channel counts and SGA written in
torch (vectorised over batch, channels, disparities and the other image axis; one Python
step per position along the scan).

Deviations, for CPU budgets: features at 1/4 instead of 1/3 resolution (image sizes of
the simulator divide by 4), one SGA block and one LGA block, SGA weights shared across
cost channels. Dropout follows every ReLU (the paper's modification), with its rate from
config, so one class serves the plain net, the Ensemble members and MC-Dropout.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import lightning as L  # noqa: N812
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from ipr_exp.data.calib import StereoCalib

SGA_WEIGHTS = 5  # w0..w4 of C_A(p,d) = w0 C + w1 C_A(p-r,d) + w2 C_A(p-r,d-1) + ...


class StereoInputError(ValueError):
    """An input the stereo net cannot use: mismatched sizes, NaN, wrong channels."""


class CheckpointMismatchError(ValueError):
    """A checkpoint that was written by another architecture or configuration."""


# ----------------------------------------------------------------------------- aggregation


def _sga_scan(cost: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """SGA along the last axis, from index 0 upwards (direction r = one step left).

    ``cost`` (B, C, D, H, W), ``w`` (B, 5, H, W) already L1-normalised. Vectorised over
    everything but the scan axis: one step per position. Outside the volume (before the
    first position, at d-1 < 0 and d+1 >= D) the aggregated cost is 0.
    """
    # unbind once: slicing per step would make autograd build a full-size gradient per step
    costs = cost.unbind(-1)
    ws = w[:, :, None, None].unbind(-1)  # each (B,5,1,1,H)
    prev = torch.zeros_like(costs[0])
    out = []
    for c_x, w_x in zip(costs, ws, strict=True):
        d_minus = F.pad(prev[:, :, :-1], (0, 0, 1, 0))  # C_A(p-r, d-1)
        d_plus = F.pad(prev[:, :, 1:], (0, 0, 0, 1))    # C_A(p-r, d+1)
        best = prev.amax(dim=2, keepdim=True)           # max_i C_A(p-r, i)
        w0, w1, w2, w3, w4 = w_x.unbind(1)
        prev = w0 * c_x + w1 * prev + w2 * d_minus + w3 * d_plus + w4 * best
        out.append(prev)
    return torch.stack(out, dim=-1)


def normalise_sga_weights(raw: torch.Tensor) -> torch.Tensor:
    """(B, 4*5, H, W) raw guidance -> (B, 4, 5, H, W), L1-normalised per direction."""
    b, _, h, w = raw.shape
    raw = raw.view(b, 4, SGA_WEIGHTS, h, w)
    return raw / (raw.abs().sum(dim=2, keepdim=True) + 1e-6)


def sga(cost: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Semi-global aggregation in 4 directions (left->right, right->left, top->bottom,
    bottom->top) combined by max. ``weights`` (B, 4, 5, H, W), L1-normalised."""
    lr = _sga_scan(cost, weights[:, 0])
    rl = _sga_scan(cost.flip(-1), weights[:, 1].flip(-1)).flip(-1)
    ct, wt = cost.transpose(-1, -2), weights.transpose(-1, -2)
    tb = _sga_scan(ct, wt[:, 2]).transpose(-1, -2)
    bt = _sga_scan(ct.flip(-1), wt[:, 3].flip(-1)).flip(-1).transpose(-1, -2)
    return torch.maximum(torch.maximum(lr, rl), torch.maximum(tb, bt))


def _lga_shifts(kernel: int) -> list[tuple[int, int, int]]:
    """(disparity, row, column) offsets into the padded volume, in weight-channel order."""
    return [(dd, dy, dx) for dd in range(3) for dy in range(kernel) for dx in range(kernel)]


class _LGASum(torch.autograd.Function):
    """sum_i w_i * shift_i(cost) with a hand-written backward.

    Why not plain autograd: each of the 3 k^2 shifted views is a slice of the padded
    volume, and autograd's backward of a slice allocates and zero-fills a tensor of the
    whole padded volume per slice (75 full-resolution volumes per step at k = 5, most of
    a training step's time). Here the backward accumulates into one buffer in place.
    Its ``vmap`` rule folds the vmapped dimension (the Ensemble's members, in its
    torch.func pass) into the batch: torch has no batching rule for the in-place
    ``addcmul_`` and would otherwise fall back to a slow per-member loop.
    """

    @staticmethod
    def forward(cost: torch.Tensor, wts: torch.Tensor, kernel: int) -> torch.Tensor:
        d, h, w = cost.shape[-3:]
        p = kernel // 2
        padded = F.pad(cost, (p, p, p, p, 1, 1))  # (B, D+2, H+2p, W+2p)
        out = torch.zeros_like(cost)
        for i, (dd, dy, dx) in enumerate(_lga_shifts(kernel)):
            out.addcmul_(wts[:, i:i + 1], padded[:, dd:dd + d, dy:dy + h, dx:dx + w])
        return out

    @staticmethod
    def vmap(info: Any, in_dims: tuple, cost: torch.Tensor, wts: torch.Tensor,
             kernel: int) -> tuple[torch.Tensor, int]:
        n = info.batch_size
        cost_dim, wts_dim, _ = in_dims
        cost = cost.movedim(cost_dim, 0) if cost_dim is not None else \
            cost.expand(n, *cost.shape)
        wts = wts.movedim(wts_dim, 0) if wts_dim is not None else wts.expand(n, *wts.shape)
        out = _LGASum.apply(cost.flatten(0, 1), wts.flatten(0, 1), kernel)
        return out.unflatten(0, (n, -1)), 0

    @staticmethod
    def setup_context(ctx: Any, inputs: tuple, output: torch.Tensor) -> None:
        cost, wts, kernel = inputs
        ctx.save_for_backward(cost, wts)
        ctx.kernel = kernel

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> tuple:
        cost, wts = ctx.saved_tensors
        kernel = ctx.kernel
        d, h, w = cost.shape[-3:]
        p = kernel // 2
        padded = F.pad(cost, (p, p, p, p, 1, 1))
        g_pad = torch.zeros_like(padded)
        g_w = torch.empty_like(wts)
        for i, (dd, dy, dx) in enumerate(_lga_shifts(kernel)):
            window = (slice(None), slice(dd, dd + d), slice(dy, dy + h), slice(dx, dx + w))
            g_w[:, i] = (grad * padded[window]).sum(dim=1)
            g_pad[window].addcmul_(wts[:, i:i + 1], grad)
        return g_pad[:, 1:1 + d, p:p + h, p:p + w], g_w, None


def lga(cost: torch.Tensor, raw: torch.Tensor, kernel: int = 5) -> torch.Tensor:
    """Local guided aggregation over a kernel x kernel x 3 (disparity) neighbourhood.

    ``cost`` (B, D, H, W), ``raw`` (B, 3 k^2, H, W) guidance weights, L1-normalised per
    pixel here. A sum over shifted views, so no (B, D, 3k^2, H, W) tensor is built.
    """
    k2 = kernel * kernel
    if raw.shape[1] != 3 * k2:
        raise ValueError(f"lga: expected {3 * k2} weight channels, got {raw.shape[1]}")
    wts = (raw / (raw.abs().sum(dim=1, keepdim=True) + 1e-6)).contiguous()
    return _LGASum.apply(cost.contiguous(), wts, int(kernel))


# ----------------------------------------------------------------------------- the network


def _conv(cin: int, cout: int, k: int, stride: int, p: float) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, k, stride, k // 2), nn.ReLU(inplace=True), nn.Dropout(p)]


class GANetLike(nn.Module):
    """GA-Net-like stereo network: rectified RGB pair -> disparity (pixels, full res).

    ``max_disp`` is the full-resolution disparity range and must be divisible by
    ``downsample``. ``dropout`` is the rate after every ReLU (0 disables it).
    """

    def __init__(self, max_disp: int = 48, channels: int = 16, cost_channels: int = 8,
                 dropout: float = 0.1, downsample: int = 4, lga_kernel: int = 5,
                 min_disparity: float = 0.25) -> None:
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
        self.hparams_dict: dict[str, Any] = dict(
            max_disp=max_disp, channels=channels, cost_channels=cost_channels,
            dropout=dropout, downsample=downsample, lga_kernel=lga_kernel,
            min_disparity=min_disparity)
        self.max_disp, self.downsample = int(max_disp), int(downsample)
        self.lga_kernel, self.min_disparity = int(lga_kernel), float(min_disparity)
        c, cc, p = channels, cost_channels, dropout
        stride2 = 2 if downsample == 4 else 1
        # shared feature extractor (both images), 1/downsample resolution
        self.features = nn.Sequential(
            *_conv(3, c, 5, 2, p), *_conv(c, c, 3, stride2, p), *_conv(c, c, 3, 1, p),
            nn.Conv2d(c, c, 3, 1, 1))
        self.cost_in = nn.Sequential(nn.Conv3d(2 * c, cc, 3, 1, 1), nn.ReLU(inplace=True),
                                     nn.Dropout(p))
        # guidance branch: SGA weights from the left features and the downsampled image
        self.guide_sga = nn.Sequential(*_conv(c + 3, c, 3, 1, p),
                                       nn.Conv2d(c, 4 * SGA_WEIGHTS, 3, 1, 1))
        self.cost_out = nn.Sequential(nn.Conv3d(cc, cc, 3, 1, 1), nn.ReLU(inplace=True),
                                      nn.Dropout(p), nn.Conv3d(cc, 1, 3, 1, 1))
        # full-resolution guidance for LGA
        self.guide_lga = nn.Sequential(*_conv(3, c, 3, 1, p),
                                       nn.Conv2d(c, 3 * lga_kernel ** 2, 3, 1, 1))

    def cost_volume(self, fl: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        """Concatenation volume (B, 2C, D/ds, H, W); zero where the shift leaves the image."""
        b, c, h, w = fl.shape
        nd = self.max_disp // self.downsample
        vol = fl.new_zeros(b, 2 * c, nd, h, w)
        for d in range(nd):
            vol[:, :c, d, :, d:] = fl[:, :, :, d:]
            vol[:, c:, d, :, d:] = fr[:, :, :, :w - d] if d else fr
        return vol

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """(B,3,H,W) float images in [-0.5, 0.5] -> (B,H,W) disparity in pixels."""
        check_pair_tensors(left, right)
        # standard NCHW layout: images permuted from HWC arrays arrive channels-last, the
        # convolutions keep that layout, and LGA's per-channel weight slices are then
        # strided: a whole pass ran ~6x slower on such input
        left, right = left.contiguous(), right.contiguous()
        h, w = left.shape[-2:]
        m = self.downsample
        ph, pw = (-h) % m, (-w) % m
        if ph or pw:  # pad to a multiple of the downsampling, crop the output back
            left = F.pad(left, (0, pw, 0, ph), mode="replicate")
            right = F.pad(right, (0, pw, 0, ph), mode="replicate")
        fl, fr = self.features(left), self.features(right)
        vol = self.cost_in(self.cost_volume(fl, fr))
        small = F.interpolate(left, size=fl.shape[-2:], mode="bilinear", align_corners=False)
        weights = normalise_sga_weights(self.guide_sga(torch.cat([fl, small], dim=1)))
        vol = sga(vol, weights)
        score = self.cost_out(vol)  # (B,1,D/ds,h,w)
        full = F.interpolate(score, size=(self.max_disp, *left.shape[-2:]), mode="trilinear",
                             align_corners=False)[:, 0]
        full = lga(full, self.guide_lga(left), self.lga_kernel)
        prob = torch.softmax(full, dim=1)
        disps = torch.arange(self.max_disp, dtype=prob.dtype, device=prob.device)
        disp = (prob * disps[None, :, None, None]).sum(dim=1)  # soft-argmin
        return disp[:, :h, :w]

    def dropout_modules(self) -> list[nn.Dropout]:
        return [m for m in self.modules() if isinstance(m, nn.Dropout)]


# ----------------------------------------------------------------------------- inputs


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


# ----------------------------------------------------------------------------- checkpoints


def load_net_checkpoint(path: Path, cls: type[nn.Module], expected: dict[str, Any] | None = None,
                        key: str = "net_kwargs") -> nn.Module:
    """Build ``cls`` from a Lightning checkpoint written by our modules, checking that it
    holds the same architecture (class and constructor arguments) that config asks for."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    hp = ckpt.get("hyper_parameters", {}) if isinstance(ckpt, dict) else {}
    arch = hp.get("architecture")
    if arch != cls.__name__:
        raise CheckpointMismatchError(
            f"{path.name}: checkpoint holds a {arch or 'non-ipr_exp'} model, not a "
            f"{cls.__name__} ({path})")
    kwargs = dict(hp.get(key, {}))
    if expected is not None:
        diff = {k: (kwargs.get(k), v) for k, v in expected.items() if kwargs.get(k) != v}
        if diff:
            text = ", ".join(f"{k}: checkpoint {a!r} vs config {b!r}"
                             for k, (a, b) in sorted(diff.items()))
            raise CheckpointMismatchError(
                f"{path.name}: checkpoint was trained with another configuration ({text}); "
                f"delete it or match the config ({path})")
    net = cls(**kwargs)
    prefix = "net."
    state = {k[len(prefix):]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise CheckpointMismatchError(f"{path.name}: weights do not fit {cls.__name__}: "
                                      f"{first} ({path})") from None
    return net


def n_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def disp_range_for(fx_baseline: float, min_depth_m: float, multiple: int = 4) -> int:
    """Disparity range reaching ``min_depth_m``, rounded up to ``multiple``."""
    return int(multiple * math.ceil(fx_baseline / min_depth_m / multiple))


# ----------------------------------------------------------------------------- training


class StereoNetModule(L.LightningModule):
    """Lightning module: smooth-L1 on disparity where ground truth is valid and in range.

    The checkpoint's hyper-parameters hold the architecture name and the net's
    constructor arguments, so :func:`load_net_checkpoint` can refuse another
    architecture with a clear message.
    """

    def __init__(self, net_kwargs: dict[str, Any], lr: float = 1e-3,
                 architecture: str = "GANetLike", log_prefix: str = "stereo_net") -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["log_prefix"])  # same params for every member
        self.net = GANetLike(**net_kwargs)
        self.lr, self.log_prefix = float(lr), log_prefix

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        return self.net(left, right)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        pred = self.net(batch["left"], batch["right"])
        gt = batch["disparity"]
        valid = torch.isfinite(gt) & (gt > 0) & (gt < self.net.max_disp - 1)
        if not valid.any():  # keep the graph (DDP needs every rank to backprop)
            loss = pred.sum() * 0.0
        else:
            loss = F.smooth_l1_loss(pred[valid], gt[valid])
        self.log(f"{self.log_prefix}/train_loss", loss, on_step=False, on_epoch=True,
                 batch_size=gt.shape[0], sync_dist=True)
        return loss

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.parameters(), lr=self.lr)


class TrainedStereoNet:
    """A trained GA-Net-like checkpoint behind SGBM's disparity interface.

    ``experiment=stereo_accuracy`` measures any perception function that offers
    ``range_for`` and ``disparity``; this lets it measure the learned net (by default the
    first Ensemble member, which is also the net that IPr introspects).
    """

    def __init__(self, checkpoint: str, device: str = "cpu") -> None:
        self.net = load_net_checkpoint(Path(checkpoint), GANetLike).to(device).eval()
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
