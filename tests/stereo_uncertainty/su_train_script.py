"""A tiny stereo-net fit run as its own process: killed (resume test) or under DDP.

usage: python su_train_script.py CKPT_DIR EPOCHS SLEEP_S [ddp]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import lightning as L  # noqa: N812
import numpy as np
import torch
import yaml

from ipr_exp.training.datasets import CropDataset, seeded_loader
from ipr_exp.training.stereo_module import StereoNetModule
from ipr_exp.training.trainer import TrainerSettings, fit_resumable

REPO = Path(__file__).resolve().parents[2]
TINY = dict(max_disp=8, channels=4, cost_channels=2, dropout=0.1, downsample=4)


def tiny_data(n: int = 8, h: int = 16, w: int = 24) -> CropDataset:
    rng = np.random.default_rng(0)
    left = rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8)
    right = np.roll(left, -2, axis=2)
    disp = np.full((n, h, w), 2.0, np.float32)
    return CropDataset({"left": left, "right": right, "disparity": disp}, (16, 16))


class Recorder(L.Callback):
    """Writes which epoch a fit starts at and each rank's world size."""

    def __init__(self, out: Path, sleep_s: float) -> None:
        self.out, self.sleep_s = out, sleep_s

    def on_train_start(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        (self.out / f"start_rank{trainer.global_rank}.txt").write_text(
            f"{trainer.current_epoch} {trainer.world_size}")

    def on_train_batch_end(self, *args: object) -> None:
        time.sleep(self.sleep_s)


def settings(ddp: bool) -> TrainerSettings:
    cfg = yaml.safe_load((REPO / "conf" / "trainer" / "cpu.yaml").read_text())
    if ddp:  # ddp.yaml extends cpu.yaml (its defaults list)
        over = yaml.safe_load((REPO / "conf" / "trainer" / "ddp.yaml").read_text())
        over.pop("defaults")
        cfg.update(over)
    cfg.pop("_target_")
    if ddp:
        cfg.update(accelerator="cpu", devices=2, process_group_backend="gloo",
                   deterministic=True)
    return TrainerSettings(**cfg)


def main(ckpt_dir: Path, epochs: int, sleep_s: float, ddp: bool) -> StereoNetModule:
    torch.manual_seed(0)
    module = StereoNetModule(TINY, lr=1e-3)
    loader = seeded_loader(tiny_data(), batch_size=2, seed=0)
    return fit_resumable(module, loader, settings(ddp), epochs, ckpt_dir, seed=0,
                         callbacks=[Recorder(ckpt_dir, sleep_s)])


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    main(out, int(sys.argv[2]), float(sys.argv[3]), len(sys.argv) > 4 and sys.argv[4] == "ddp")
