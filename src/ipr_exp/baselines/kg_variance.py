"""KG: a stereo net that predicts its own variance (Kendall and Gal 2017, aleatoric).

The baseline the paper's comparison leaves out: instead of sampling (MC-Dropout,
Ensembles) or a separate introspection function trained on another sensor (IPr), F's own
architecture gets a second output, log sigma of its disparity per pixel, and the pair is
trained against ground truth by the Gaussian NLL ("learned loss attenuation"):

    L = 1/2 exp(-2 s) (d - d_gt)^2 + s,    s = log sigma_d.

Our choices, for the CPU budget: the net starts from F's trained weights (member 0) and
is fine-tuned for a short schedule on the same training frames (KG train from scratch);
F's coarse stages keep their smooth-L1 deep supervision, the final disparity carries the
NLL. The head sees the left image, the final disparity and the disagreement between the
coarsest and the final stage (where refinement moved the estimate most, matching was
ambiguous). The depth spread follows by first-order propagation through z = f b / d,
sigma_z = sigma_d z / d (+ ``min_sigma_m``), as for IPr's pixel net.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from hydra.utils import instantiate
from torch import nn

from ipr_exp.components import dotted_path, import_object
from ipr_exp.contracts.checkpoints import load_net_checkpoint
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.contracts.failure import FAILURE_THRESHOLD_M, MAX_DEPTH_M
from ipr_exp.contracts.ranges import Count, LearningRate, NonNegative, Positive, Size
from ipr_exp.data.frame_stack import gt_disparity
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.methods.base import (
    MethodOutput,
    MethodStage,
    PerceiveResult,
    Runner,
    UncertaintyMethod,
    batches,
    frame_tensors,
)
from ipr_exp.perception.stereo_tensors import disparity_to_depth
from ipr_exp.progress import progress
from ipr_exp.training.datasets import CropDataset, seeded_loader
from ipr_exp.training.stereo_module import STAGE_WEIGHTS, StereoNetModule, photometric_jitter
from ipr_exp.training.trainer import LAST, TrainerSettings, fingerprint, fit_resumable

#: KG's fine-tuning seed is ``seed + this``: apart from F's members and I_F's nets
SEED_OFFSET = 11


class VarianceHeadStereoNet(nn.Module):
    """F's architecture (``base_architecture``) plus a per-pixel log sigma_d head."""

    def __init__(self, base_kwargs: dict[str, Any], base_architecture: str,
                 head_channels: int = 8, max_log_sigma: float = 4.0) -> None:
        super().__init__()
        if head_channels < 1 or max_log_sigma <= 0:
            raise ValueError("kg: head_channels and max_log_sigma must be positive")
        self.hparams_dict: dict[str, Any] = dict(
            base_kwargs=dict(base_kwargs), base_architecture=base_architecture,
            head_channels=head_channels, max_log_sigma=max_log_sigma)
        self.base = import_object(base_architecture)(**base_kwargs)
        self.max_log_sigma = float(max_log_sigma)
        c = int(head_channels)
        self.head = nn.Sequential(nn.Conv2d(5, c, 3, 1, 1), nn.ReLU(inplace=True),
                                  nn.Conv2d(c, c, 3, 1, 2, dilation=2), nn.ReLU(inplace=True),
                                  nn.Conv2d(c, 1, 1))

    @property
    def max_disp(self) -> int:
        return int(self.base.max_disp)

    @property
    def min_disparity(self) -> float:
        return float(self.base.min_disparity)

    def forward(self, left: torch.Tensor, right: torch.Tensor, all_outputs: bool = False
                ) -> tuple[torch.Tensor | list[torch.Tensor], torch.Tensor]:
        """(disparity (B, H, W), or every stage's with ``all_outputs``; log sigma_d)."""
        outs = self.base(left, right, all_outputs=True)
        log_sigma = self.log_sigma(left, outs)
        return (outs if all_outputs else outs[-1]), log_sigma

    def log_sigma(self, left: torch.Tensor, outs: list[torch.Tensor]) -> torch.Tensor:
        """The head alone, on the base net's stage outputs: KG's cost beyond F's pass."""
        final = outs[-1]
        x = torch.cat([left, final[:, None] / self.max_disp,
                       (final - outs[0])[:, None] / self.max_disp], dim=1)
        return self.head(x)[:, 0].clamp(-self.max_log_sigma, self.max_log_sigma)


class KGModule(StereoNetModule):
    """F's training module with the final stage's loss replaced by KG's Gaussian NLL."""

    def __init__(self, net_kwargs: dict[str, Any], lr: float = 1e-3,
                 architecture: str = "ipr_exp.baselines.kg_variance.VarianceHeadStereoNet",
                 log_prefix: str = "kg", weight_decay: float = 1e-4, augment: float = 1.0,
                 warmup_frac: float = 0.1) -> None:
        super().__init__(net_kwargs, lr, architecture, log_prefix, weight_decay, augment,
                         warmup_frac)
        # F's members logged their hyper-parameters (lr, architecture) into the same stage
        # run, and MLflow refuses to change a logged param: KG's stay in its checkpoint
        self.save_hyperparameters(ignore=["log_prefix"], logger=False)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        left, right = photometric_jitter(batch["left"], batch["right"], self.augment)
        outs, log_sigma = self.net(left, right, all_outputs=True)
        gt = batch["disparity"]
        valid = self._valid(gt)
        if not valid.any():  # keep the graph (DDP needs every rank to backprop)
            loss = (sum(o.sum() for o in outs) + log_sigma.sum()) * 0.0
        else:
            weights = STAGE_WEIGHTS[-len(outs):]
            coarse = sum((wt * F.smooth_l1_loss(o[valid], gt[valid])
                          for wt, o in zip(weights[:-1], outs[:-1], strict=True)),
                         torch.zeros((), device=gt.device))
            s = log_sigma[valid]
            r = outs[-1][valid] - gt[valid]
            loss = coarse + weights[-1] * (0.5 * r.pow(2) * torch.exp(-2.0 * s) + s).mean()
        self.log(f"{self.log_prefix}/train_loss", loss, on_step=False, on_epoch=True,
                 batch_size=gt.shape[0], sync_dist=True)
        return loss

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        raise NotImplementedError("kg: fine-tuned without a validation split")


class KGVariance(UncertaintyMethod):
    """The KG baseline as a method: fine-tuned in perceive (it is a perception function
    of its own, trained against ground truth like F), run over the test frames there; its
    own accuracy is reported beside F's."""

    name = "KG"

    def __init__(self, epochs: Count = 2, steps_per_epoch: Size = 200, batch_size: Count = 4,
                 lr: LearningRate = 1e-3, weight_decay: NonNegative = 1e-4,
                 augment: NonNegative = 1.0,
                 head_channels: Count = 8, max_log_sigma: NonNegative = 4.0,
                 min_sigma_m: Positive = 0.02, inference_batch: Size = 2) -> None:
        if epochs < 1 or batch_size < 1 or steps_per_epoch < 0 or lr <= 0:
            raise ValueError("kg: need epochs >= 1, batch_size >= 1, steps_per_epoch >= 0, "
                             "lr > 0")
        if min_sigma_m <= 0:
            raise ValueError(f"kg.min_sigma_m must be positive, got {min_sigma_m}")
        self.epochs, self.steps, self.batch_size = int(epochs), int(steps_per_epoch), \
            int(batch_size)
        self.module_kwargs = {"lr": float(lr), "weight_decay": float(weight_decay),
                              "augment": float(augment)}
        self.head_channels, self.max_log_sigma = int(head_channels), float(max_log_sigma)
        self.min_sigma_m, self.inference_batch = float(min_sigma_m), int(inference_batch)
        self.net: VarianceHeadStereoNet | None = None
        self.max_depth_m, self.threshold_m = MAX_DEPTH_M, FAILURE_THRESHOLD_M

    def _ckpt(self, stage: MethodStage) -> Path:
        return stage.ctx.trained_part_dir() / "kg" / LAST

    def prepare(self, stage: MethodStage, members: list[nn.Module], train: dict,
                train_data_id: str) -> None:
        from ipr_exp.tracking import lightning_logger

        ev = stage.cfg.evaluation
        self.max_depth_m, self.threshold_m = float(ev.max_depth_m), float(ev.threshold_m)
        if stage.ctx.trained_dir is not None:  # applies the trained run's KG: no fit
            ckpt = stage.ctx.require(self._ckpt(stage), "perceive")
            self.net = load_net_checkpoint(ckpt).eval()
            return
        f = members[0]
        net_kwargs = {"base_kwargs": dict(f.hparams_dict),
                      "base_architecture": dotted_path(type(f)),
                      "head_channels": self.head_channels, "max_log_sigma": self.max_log_sigma}
        seed = stage.seed + SEED_OFFSET
        torch.manual_seed(seed)
        module = KGModule(net_kwargs, architecture=dotted_path(VarianceHeadStereoNet),
                          log_prefix="kg", **self.module_kwargs)
        module.net.base.load_state_dict(f.state_dict())  # fine-tuned from F
        crop = stage.cfg.schedule.stereo_crop
        ds = CropDataset({"left": train["left"], "right": train["right"],
                          "disparity": gt_disparity(train)}, (int(crop[0]), int(crop[1])),
                         length=self.steps * self.batch_size if self.steps else None)
        f_weights = [t.detach().numpy() for t in f.state_dict().values()]
        stamp = fingerprint(net_kwargs, self.module_kwargs, self.epochs, self.steps,
                            self.batch_size, list(crop), seed, train_data_id, *f_weights)
        settings: TrainerSettings = instantiate(stage.ctx.cfg.trainer)
        fit_resumable(module, seeded_loader(ds, self.batch_size, seed), settings, self.epochs,
                      self._ckpt(stage).parent, seed,
                      logger=lightning_logger(stage.ctx.tracker), stamp=stamp)
        self.net = module.net.eval()

    def depth_and_sigma(self, net: nn.Module, left: torch.Tensor, right: torch.Tensor,
                        fxb: torch.Tensor | float) -> tuple[torch.Tensor, ...]:
        """Disparity, depth and the depth error's sigma (first-order propagation)."""
        disp, log_sigma = net(left, right)
        return (disp, *self.depth_sigma(net, disp, log_sigma, fxb))

    def depth_sigma(self, net: nn.Module, disp: torch.Tensor, log_sigma: torch.Tensor,
                    fxb: torch.Tensor | float) -> tuple[torch.Tensor, torch.Tensor]:
        depth = disparity_to_depth(disp, 1.0, net.min_disparity) * fxb
        sigma = self.min_sigma_m + torch.exp(log_sigma) * depth / disp.clamp(
            min=net.min_disparity)
        return depth, sigma

    @torch.no_grad()
    def perceive(self, frames: dict, split: str) -> PerceiveResult:
        if split == "calibration":  # trained by NLL: nothing to calibrate
            return PerceiveResult()
        if self.net is None:
            raise RuntimeError("kg: prepare() was not called")
        acc = AccuracyAccumulator(self.max_depth_m, self.threshold_m)
        out: dict[str, list] = {"kg_depth": [], "kg_sigma": []}
        n = len(frames["left"])
        for sl in progress(batches(n, self.inference_batch), f"KG {split}", "batch"):
            left, right, fxb = frame_tensors(frames, sl)
            disp, depth, sigma = self.depth_and_sigma(self.net, left, right, fxb)
            out["kg_depth"].append(depth)
            out["kg_sigma"].append(sigma)
            for j, i in enumerate(range(*sl.indices(n))):
                acc.add(disp[j].numpy(), frames["depth"][i], float(frames["fxb"][i]))
        arrays = {k: torch.cat(v).numpy().astype(np.float32) for k, v in out.items()}
        return PerceiveResult(arrays, {self.name: acc})

    def outputs(self, stage: MethodStage, split: str, data: dict[str, np.ndarray],
                state: dict[str, Any]) -> list[MethodOutput]:
        return [MethodOutput(self.name, data["kg_depth"], Gaussian(data["kg_sigma"]))]

    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        return {"runner": f"{__name__}.KGVariance.cost_runner",
                "kg": str(self._ckpt(stage)), "min_sigma_m": self.min_sigma_m}

    @staticmethod
    def cost_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                    device: str) -> Runner | None:
        """``total``: one pass of the net with its head; ``uncertainty``: the head and the
        sigma propagation alone, on F's disparity as the stage outputs (like IPr's I_F)."""
        if mode not in ("total", "uncertainty"):
            return None
        net = load_net_checkpoint(Path(recipe["kg"])).to(device).eval()
        kg = KGVariance(min_sigma_m=float(recipe["min_sigma_m"]))
        left, right, fxb = inputs["left"], inputs["right"], float(inputs["fx_baseline"])
        if mode == "total":
            return lambda: kg.depth_and_sigma(net, left, right, fxb)
        outs = [inputs["disp"], inputs["disp"]]

        def head() -> tuple[torch.Tensor, torch.Tensor]:
            return kg.depth_sigma(net, outs[-1], net.log_sigma(left, outs), fxb)
        return head
