"""GA-Net's guided cost aggregation in torch: SGA and LGA (REFERENCE.md section 5).

Semi-global guided aggregation along the four scan directions, combined by max, and
local guided aggregation over a k x k x 3 neighbourhood, both with weights predicted per
pixel by a guidance branch and L1-normalised. Vectorised over batch, channels,
disparities and the other image axis; SGA takes one Python step per position along the
scan.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F  # noqa: N812

SGA_WEIGHTS = 5  # w0..w4 of C_A(p,d) = w0 C + w1 C_A(p-r,d) + w2 C_A(p-r,d-1) + ...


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
