"""Lightning trainer settings from config (``conf/trainer/*.yaml``) and a resumable fit.

One place builds every ``lightning.Trainer`` so that scaling out is a config switch
(``trainer=ddp``: Lightning's own DDP strategy, several GPUs or CPU processes) and every
fit is checkpointed into the part's work folder and resumed from ``last.ckpt`` after a
kill.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L  # noqa: N812
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from torch.utils.data import DataLoader

log = logging.getLogger(__name__)

LAST = "last.ckpt"
DONE = "done"


class TrainerSettings:
    """What a ``lightning.Trainer`` needs besides the epochs: devices and strategy.

    ``strategy``: ``auto`` (one device) or a Lightning strategy name. ``ddp_spawn``
    starts its worker processes inside ``fit``, which is what a multi-stage pipeline
    needs (``ddp`` would re-launch the whole command); ``ddp`` suits jobs launched by
    torchrun or SLURM. ``process_group_backend``: ``gloo`` for CPU processes, ``nccl``
    for GPUs, or null for Lightning's choice. ``deterministic``: true for bitwise-
    reproducible CPU runs; ``warn`` on GPUs (trilinear upsampling has no deterministic
    CUDA backward).
    """

    def __init__(self, accelerator: str = "cpu", devices: int | str = 1, num_nodes: int = 1,
                 strategy: str = "auto", process_group_backend: str | None = None,
                 precision: str = "32-true", deterministic: bool | str = True,
                 log_every_n_steps: int = 10, enable_progress_bar: bool = False,
                 num_threads: int = 0) -> None:
        self.accelerator, self.devices, self.num_nodes = accelerator, devices, int(num_nodes)
        self.strategy, self.process_group_backend = strategy, process_group_backend
        self.precision, self.deterministic = precision, deterministic
        self.log_every_n_steps = int(log_every_n_steps)
        self.enable_progress_bar = bool(enable_progress_bar)
        self.num_threads = int(num_threads)

    def _strategy(self) -> Any:
        if self.strategy == "ddp_spawn":
            # tensors go to the spawned workers through shared memory; passing file
            # descriptors fails in some containers ("unable to resize file"), files do not
            torch.multiprocessing.set_sharing_strategy("file_system")
        if self.strategy in ("ddp", "ddp_spawn") and self.process_group_backend:
            from lightning.pytorch.strategies import DDPStrategy

            start = "spawn" if self.strategy == "ddp_spawn" else "popen"
            return DDPStrategy(process_group_backend=self.process_group_backend,
                               start_method=start)
        return self.strategy

    def build(self, max_epochs: int, ckpt_dir: Path, logger: Any = False,
              callbacks: list[Any] | None = None) -> L.Trainer:
        if self.num_threads > 0:
            torch.set_num_threads(self.num_threads)
        ckpt = ModelCheckpoint(dirpath=str(ckpt_dir), filename="epoch{epoch:03d}",
                               auto_insert_metric_name=False, save_last=True,
                               every_n_epochs=1, save_top_k=1)
        return L.Trainer(
            accelerator=self.accelerator, devices=self.devices, num_nodes=self.num_nodes,
            strategy=self._strategy(), precision=self.precision,
            deterministic=self.deterministic, max_epochs=int(max_epochs),
            logger=logger, callbacks=[ckpt, *(callbacks or [])],
            default_root_dir=str(ckpt_dir), log_every_n_steps=self.log_every_n_steps,
            enable_progress_bar=self.enable_progress_bar, enable_model_summary=False,
            num_sanity_val_steps=0)


def fit_resumable(module: L.LightningModule, loader: DataLoader, settings: TrainerSettings,
                  max_epochs: int, ckpt_dir: Path, seed: int, logger: Any = False,
                  callbacks: list[Any] | None = None) -> L.LightningModule:
    """Fit ``module``, resuming from ``ckpt_dir/last.ckpt`` when a run was interrupted.

    A ``done`` marker records a finished fit; a finished fit is not repeated, its last
    checkpoint is loaded instead (so a re-run stage is cheap and gives the same weights).
    """
    ckpt_dir = Path(ckpt_dir)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    last = ckpt_dir / LAST
    done = ckpt_dir / DONE
    if done.exists() and last.exists():
        state = torch.load(last, map_location="cpu", weights_only=False)
        if int(state.get("epoch", -1)) + 1 >= max_epochs:
            module.load_state_dict(state["state_dict"])
            log.info("%s: training finished earlier; loaded %s", ckpt_dir.name, last)
            return module
        done.unlink()  # asked for more epochs than were trained: continue from last
    L.seed_everything(seed, workers=True, verbose=False)
    trainer = settings.build(max_epochs, ckpt_dir, logger=logger, callbacks=callbacks)
    resume = str(last) if last.exists() else None
    if resume:
        log.info("%s: resuming from %s", ckpt_dir.name, last)
    trainer.fit(module, loader, ckpt_path=resume)
    if trainer.is_global_zero:
        done.write_text(f"epochs={max_epochs}\n")
    return module
