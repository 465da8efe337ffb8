"""F's training recipe learns: on a tiny synthetic textured scene with a known disparity,
a few hundred steps of the real module, trainer and schedule bring the end-point error
from several pixels to under one. A broken recipe (saturated soft-argmin, lost gradient,
wrong loss mask, a schedule that never steps) fails here, not after a 40-minute run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import gaussian_filter

from ipr_exp.perception.stereo_tensors import images_to_tensor
from ipr_exp.training.datasets import CropDataset, seeded_loader
from ipr_exp.training.stereo_module import StereoNetModule
from ipr_exp.training.trainer import TrainerSettings, fit_resumable

NET = dict(max_disp=16, channels=8, cost_channels=4, dropout=0.1, downsample=4,
           half_stage=True, refine_channels=8)


def _scene(n: int, seed: int, h: int = 32, w: int = 64) -> dict[str, np.ndarray]:
    """Textured pairs of two fronto-parallel planes (top and bottom half) at random
    disparities in [2, 12] px; the right image is the left one shifted."""
    rng = np.random.default_rng(seed)
    left, right, disp = [], [], []
    for _ in range(n):
        tex = gaussian_filter(rng.uniform(0, 255, (h, w + 16, 3)), (0.7, 0.7, 0))
        d_top, d_bottom = rng.uniform(2, 12, 2)
        img_l = tex[:, :w]
        img_r = np.empty_like(img_l)
        dmap = np.empty((h, w), np.float32)
        xs = np.arange(w)
        for rows, d in ((slice(0, h // 2), d_top), (slice(h // 2, h), d_bottom)):
            for c in range(3):  # right(x) = left(x + d), sub-pixel by interpolation
                for y in range(*rows.indices(h)):
                    img_r[y, :, c] = np.interp(xs + d, np.arange(w + 16), tex[y, :, c])
            dmap[rows] = d
        left.append(img_l.clip(0, 255).astype(np.uint8))
        right.append(img_r.clip(0, 255).astype(np.uint8))
        disp.append(dmap)
    return {"left": np.stack(left), "right": np.stack(right), "disparity": np.stack(disp)}


def _epe(module: StereoNetModule, data: dict[str, np.ndarray]) -> float:
    with torch.no_grad():
        pred = module.net.eval()(images_to_tensor(data["left"]),
                                 images_to_tensor(data["right"])).numpy()
    valid = np.arange(pred.shape[-1])[None, None, :] >= 14  # match inside the right image
    return float(np.abs(pred - data["disparity"])[np.broadcast_to(valid, pred.shape)].mean())


def test_the_stereo_net_learns_to_match_within_a_few_hundred_steps(tmp_path: Path) -> None:
    torch.manual_seed(0)
    train, held_out = _scene(24, seed=1), _scene(6, seed=2)
    module = StereoNetModule(NET, lr=4e-3)
    before = _epe(module, held_out)
    ds = CropDataset(train, (32, 64), length=4 * 150)
    settings = TrainerSettings(num_threads=1)
    fit_resumable(module, seeded_loader(ds, 4, seed=0), settings, 2, tmp_path / "fit", seed=0)
    after = _epe(module, held_out)
    assert before > 2.0, before  # untrained: no better than guessing
    assert after < 1.0, (before, after)
