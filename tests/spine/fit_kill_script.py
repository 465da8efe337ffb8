"""Fit one learned part (patch classifier or cost-map net) into a folder, slowly enough
for a test to kill it between epochs; prints nothing, writes the final weights."""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch

logging.disable(logging.WARNING)


class _Slow(L.Callback):
    """A pause after every epoch (after its checkpoint): room for the kill."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def on_train_epoch_end(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        time.sleep(self.seconds)


def toy_patches() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    y = rng.choice(4, 240, p=[0.15, 0.7, 0.05, 0.1])
    colours = np.array([[200, 30, 30], [30, 200, 30], [30, 30, 200], [200, 200, 30]])
    x = colours[y][:, None, None, :] * 0.7 + rng.integers(0, 80, (240, 9, 9, 3))
    return x.clip(0, 255).astype(np.uint8), y


def fit_patch_classifier(ckpt: Path, epochs: int, pause: float) -> torch.Tensor:
    from ipr_exp.introspection import patch_classifier as pc

    model = pc.PatchClassifier(input_size=16, width_mult=0.25, hidden=[32, 16], epochs=epochs,
                               samples_per_epoch=240, batch_size=32, dropout=0.5)
    x, y = toy_patches()
    model.fit(x, y, ckpt, seed=0, stamp="toy", callbacks=[_Slow(pause)])
    return torch.cat([p.detach().flatten() for p in model.module.parameters()])


def fit_costmap(ckpt: Path, epochs: int, pause: float) -> torch.Tensor:
    import cv2

    from ipr_exp.introspection.costmap_net import (
        CostmapDataset,
        CostmapModule,
        CostmapNetSettings,
    )
    from ipr_exp.training.trainer import TrainerSettings, fit_resumable

    ckpt.parent.mkdir(parents=True, exist_ok=True)
    items = []
    rng = np.random.default_rng(0)
    for i in range(2):
        paths = [ckpt.parent / f"{k}{i}.png" for k in ("img", "cost", "mask")]
        cost = np.zeros((48, 64), np.uint8)
        cost[:, :32] = 255
        for p, a in zip(paths, (rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), cost,
                                np.full((48, 64), 255, np.uint8)), strict=True):
            cv2.imwrite(str(p), a)
        items.append(tuple(paths))
    s = CostmapNetSettings(width_mult=0.35, decoder_channels=8, epochs=epochs, batch_size=2,
                           input_width=64)
    L.seed_everything(0, workers=True)  # as the train stage: before the weight init
    module = CostmapModule(s)
    loader = torch.utils.data.DataLoader(CostmapDataset(items, 64), batch_size=2,
                                         shuffle=True, num_workers=0,
                                         generator=torch.Generator().manual_seed(0))
    fit_resumable(module, loader, TrainerSettings(), epochs, ckpt, seed=None, stamp="toy",
                  save_top_k=0, callbacks=[_Slow(pause)])
    return torch.cat([p.detach().flatten() for p in module.state_dict().values()
                      if p.dtype.is_floating_point])


if __name__ == "__main__":
    kind, ckpt, epochs, pause, out, threads = sys.argv[1:7]
    # the caller's thread count: a conv's float sums can depend on how it is split
    torch.set_num_threads(int(threads))
    fit = fit_patch_classifier if kind == "patch_classifier" else fit_costmap
    weights = fit(Path(ckpt), int(epochs), float(pause))
    np.save(out, weights.numpy())
