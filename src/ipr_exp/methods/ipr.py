"""IPr as a method of the learned-stereo experiment: I_F, the pixel introspection net(s).

IPr(F) = I_F: trained in the train stage by NLL on the cross-sensor labeler's errors of F
(``label/train_errors.npz``, never ground truth), then run over F's own outputs on the
test frames. Its estimate is F's depth, unchanged. ``introspection_members`` nets from
different seeds form IPr-Ensemble (their Gaussians averaged as one mixture), reported on
the splits listed in ``ensemble_splits`` (the paper shows it out of distribution).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from torch import nn

from ipr_exp.components import component_kwargs
from ipr_exp.contracts.checkpoints import load_net_checkpoint
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.contracts.members import member_seeds
from ipr_exp.contracts.ranges import Size
from ipr_exp.data.errors import DataError
from ipr_exp.introspection.pixel_net import PixelNetModule, ensemble_gaussian
from ipr_exp.methods.base import (
    CONFORMAL_SPLIT,
    MethodOutput,
    MethodStage,
    Runner,
    UncertaintyMethod,
    batches,
)
from ipr_exp.training.datasets import CropDataset, seeded_loader
from ipr_exp.training.trainer import TrainerSettings, fingerprint, fit_resumable

#: I_F's seeds are ``seed + this + 1000 k``: apart from F's members' (``seed + 1000 m``)
SEED_OFFSET = 7


class IPr(UncertaintyMethod):
    """I_F's Gaussian per pixel around F's depth; ``batch`` frames per inference pass."""

    name = "IPr"

    def __init__(self, ensemble_splits: list[str] | tuple[str, ...] = ("ood_test",),
                 batch: Size = 4) -> None:
        self.ensemble_splits = tuple(str(s) for s in ensemble_splits)
        self.batch = int(batch)
        self._nets: list[nn.Module] | None = None

    def _members(self, stage: MethodStage) -> int:
        return int(stage.cfg.schedule.introspection_members)

    def fit(self, stage: MethodStage) -> dict[str, Any]:
        data = stage.ctx.load_npz("perceive/train.npz", "perceive")
        errors = stage.ctx.load_npz("label/train_errors.npz", "label")["error"]
        if not np.isfinite(errors).any():
            raise DataError("stereo_uncertainty: no pixel has a supervisory depth; cannot "
                            "train the introspection function")
        cfg, sched = stage.cfg, stage.cfg.schedule
        settings: TrainerSettings = instantiate(stage.ctx.cfg.trainer)
        ds = CropDataset({"left": data["left"], "disparity": data["f_disp"],
                          "depth": data["f_depth"], "error": errors},
                         (int(sched.crop_height), int(sched.crop_width)))
        net_kwargs = component_kwargs(cfg.introspection)
        architecture = str(cfg.introspection._target_)
        intro_sched = {k: v for k, v in OmegaConf.to_container(sched, resolve=True).items()
                       if k.startswith(("introspection_", "crop_"))}
        from ipr_exp.tracking import lightning_logger

        for k, seed in enumerate(member_seeds(stage.seed, self._members(stage), SEED_OFFSET)):
            torch.manual_seed(seed)
            module = PixelNetModule(net_kwargs, lr=float(sched.introspection_lr),
                                    architecture=architecture, log_prefix=f"pixel_net{k}")
            loader = seeded_loader(ds, int(sched.introspection_batch_size), seed)
            stamp = fingerprint(net_kwargs, intro_sched, seed, errors,
                                data["f_disp"])
            fit_resumable(module, loader, settings, int(sched.introspection_epochs),
                          stage.ctx.checkpoint_dir("pixel_net", k), seed,
                          logger=lightning_logger(stage.ctx.tracker), stamp=stamp)
        return {"members": self._members(stage)}

    def _pixel_files(self, stage: MethodStage) -> list[Path]:
        return stage.member_ckpts("pixel_net", self._members(stage), "train")

    def _load_nets(self, stage: MethodStage) -> list[nn.Module]:
        if self._nets is None:
            intro = stage.cfg.introspection
            self._nets = [load_net_checkpoint(p, str(intro._target_), component_kwargs(intro))
                          for p in self._pixel_files(stage)]
        return self._nets

    @torch.no_grad()
    def sigmas(self, nets: list[nn.Module], data: dict[str, np.ndarray]) -> np.ndarray:
        """(K, N, H, W) predicted sigma of F's depth error, one map per introspection net."""
        from ipr_exp.perception.stereo_tensors import images_to_tensor

        out = []
        for net in nets:
            maps = []
            for sl in batches(len(data["left"]), self.batch):
                left = images_to_tensor(data["left"][sl])
                maps.append(net.eval()(left, torch.from_numpy(data["f_disp"][sl]),
                                       torch.from_numpy(data["f_depth"][sl])))
            out.append(torch.cat(maps).numpy())
        return np.stack(out)

    def outputs(self, stage: MethodStage, split: str, data: dict[str, np.ndarray],
                state: dict[str, Any]) -> list[MethodOutput]:
        sig = self.sigmas(self._load_nets(stage), data)
        rows = [MethodOutput(self.name, data["f_depth"], Gaussian(sig[0]))]
        if split in self.ensemble_splits or split == CONFORMAL_SPLIT:
            mixed = ensemble_gaussian(torch.from_numpy(sig)).numpy()
            rows.append(MethodOutput(f"{self.name}-Ensemble", data["f_depth"],
                                     Gaussian(mixed)))
        return rows

    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        return {"runner": f"{__name__}.IPr.cost_runner",
                "stereo": str(stage.stereo_files()[0]),
                "pixel": str(self._pixel_files(stage)[0])}

    @staticmethod
    def cost_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, Any],
                    device: str) -> Runner | None:
        """``uncertainty``: I_F alone on F's inputs and outputs (its extra cost);
        ``total``: F's pass, then I_F."""
        from ipr_exp.perception.stereo_net_loading import load_stereo_net
        from ipr_exp.perception.stereo_tensors import disparity_to_depth

        pix = load_net_checkpoint(Path(recipe["pixel"])).to(device).eval()
        left = inputs["left"]
        if mode == "uncertainty":
            disp, depth = inputs["disp"], inputs["depth"]
            return lambda: pix(left, disp, depth)
        net = load_stereo_net(Path(recipe["stereo"])).to(device).eval()
        right, fxb = inputs["right"], float(inputs["fx_baseline"])

        def run_total() -> Any:
            d = net(left, right)
            z = disparity_to_depth(d, fxb, net.min_disparity)
            return z, pix(left, d, z)
        return run_total
