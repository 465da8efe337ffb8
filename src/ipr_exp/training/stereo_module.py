"""Training the learned stereo net F: the Lightning module and its augmentation."""

from __future__ import annotations

from typing import Any

import lightning as L  # noqa: N812
import torch
import torch.nn.functional as F  # noqa: N812

from ipr_exp.components import dotted_path, import_object
from ipr_exp.perception.stereo_net import GANetLike

#: the default architecture of F (``conf/perception/stereo_net.yaml``'s ``_target_``)
GANET = dotted_path(GANetLike)

#: loss weight of each stage's output, coarse first (the last is the final disparity)
STAGE_WEIGHTS = (0.5, 0.7, 1.0)


def photometric_jitter(left: torch.Tensor, right: torch.Tensor, strength: float
                       ) -> tuple[torch.Tensor, torch.Tensor]:
    """Random gain, bias and gamma per image pair, a little different between the two
    images (cameras differ): the net must match structure, not brightness. Draws from
    torch's global generator (seeded and checkpointed)."""
    if strength <= 0:
        return left, right
    b = left.shape[0]

    def draw(scale: float) -> torch.Tensor:
        return (torch.rand(b, 1, 1, 1) * 2 - 1) * scale

    gain, bias, gamma = 1 + draw(0.4 * strength), draw(0.1 * strength), \
        torch.exp(draw(0.3 * strength))
    out = []
    for img in (left, right):
        g = gain * (1 + draw(0.05 * strength))
        x = ((img + 0.5).clamp(0, 1) ** gamma) * g + bias
        out.append(x.clamp(0, 1) - 0.5)
    return out[0], out[1]


class StereoNetModule(L.LightningModule):
    """Lightning module: smooth-L1 on every stage's disparity where ground truth is valid
    and in range (deep supervision, GA-Net-style), AdamW with a one-cycle learning-rate
    schedule over the whole fit, photometric augmentation; validation end-point error
    and bad-2 per epoch on held-out frames (``val_history`` keeps them in the checkpoint).

    ``architecture`` is the net's class as a dotted path (the perception config's
    ``_target_``); the checkpoint's hyper-parameters hold it and the net's constructor
    arguments, so :func:`load_net_checkpoint` rebuilds that class and refuses another
    with a clear message.
    """

    def __init__(self, net_kwargs: dict[str, Any], lr: float = 1e-3,
                 architecture: str = GANET, log_prefix: str = "stereo_net",
                 weight_decay: float = 1e-4, augment: float = 1.0,
                 warmup_frac: float = 0.1) -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["log_prefix"])  # same params for every member
        self.net = import_object(architecture)(**net_kwargs)
        self.lr, self.log_prefix = float(lr), log_prefix
        self.weight_decay, self.augment = float(weight_decay), float(augment)
        self.warmup_frac = float(warmup_frac)
        self.val_history: list[dict[str, float]] = []
        self._val: list[torch.Tensor] = []

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        return self.net(left, right)

    def on_train_epoch_start(self) -> None:
        # Lightning keeps each submodule's train/eval mode as it finds it: a net that was
        # evaluated before the fit (net.eval()) would otherwise train with frozen
        # BatchNorm statistics and no dropout, and learn nothing
        self.net.train()

    def _valid(self, gt: torch.Tensor) -> torch.Tensor:
        return torch.isfinite(gt) & (gt > 0) & (gt < self.net.max_disp - 1)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        left, right = photometric_jitter(batch["left"], batch["right"], self.augment)
        outs = self.net(left, right, all_outputs=True)
        gt = batch["disparity"]
        valid = self._valid(gt)
        weights = STAGE_WEIGHTS[-len(outs):]
        if not valid.any():  # keep the graph (DDP needs every rank to backprop)
            loss = sum(o.sum() for o in outs) * 0.0
        else:
            loss = sum(wt * F.smooth_l1_loss(o[valid], gt[valid])
                       for wt, o in zip(weights, outs, strict=True))
        self.log(f"{self.log_prefix}/train_loss", loss, on_step=False, on_epoch=True,
                 batch_size=gt.shape[0], sync_dist=True)
        return loss

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        pred = self.net(batch["left"], batch["right"])
        gt = batch["disparity"]
        valid = self._valid(gt)
        err = (pred - gt).abs()[valid]
        self._val.append(torch.stack([err.sum(), (err > 2).sum(), err.new_tensor(err.numel())]))

    def on_validation_epoch_end(self) -> None:
        if not self._val:
            return
        tot = torch.stack(self._val).sum(dim=0)
        self._val.clear()
        n = float(tot[2].clamp(min=1))
        row = {"epoch": float(self.current_epoch), "val_epe_px": float(tot[0]) / n,
               "val_bad_2": float(tot[1]) / n}
        self.val_history.append(row)
        self.log(f"{self.log_prefix}/val_epe_px", row["val_epe_px"], sync_dist=True)
        self.log(f"{self.log_prefix}/val_bad_2", row["val_bad_2"], sync_dist=True)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["val_history"] = list(self.val_history)

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.val_history = list(checkpoint.get("val_history", []))

    def configure_optimizers(self) -> Any:
        opt = torch.optim.AdamW(self.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        sched = torch.optim.lr_scheduler.OneCycleLR(
            opt, max_lr=self.lr, total_steps=total, pct_start=self.warmup_frac)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}
