"""MC-Dropout (Gal and Ghahramani): one net, dropout kept on at inference, S samples."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from ipr_exp.baselines.sampling import SamplingBaseline, SamplingMethod
from ipr_exp.contracts.ranges import Count, Positive, Size
from ipr_exp.methods.base import MethodStage, Runner


class MCDropout(SamplingBaseline):
    """S stochastic forward passes of one unchanged net with its dropout layers on.

    Only the dropout modules are switched to training mode; everything else stays in
    eval mode. ``seed`` (optional) makes the dropout masks reproducible per call.
    ``parallel`` (default) draws the S samples as one batch of S copies of the input,
    as one would on a GPU: dropout draws an independent mask per batch element, so the
    samples are the same in distribution as S passes, and time and memory both grow
    linearly with S (the paper's point). ``parallel=False`` runs the S passes one after
    another: peak memory stays that of one pass.
    """

    name = "MCDropout"

    def __init__(self, model: nn.Module | None = None, samples: int = 3,
                 seed: int | None = None, parallel: bool = True) -> None:
        if samples < 1:  # one pass is a sampler too (the cost's extra passes); the method
            raise ValueError(f"MCDropout: samples must be >= 1, got {samples}")  # needs 2
        self.samples, self.seed, self.parallel = int(samples), seed, bool(parallel)
        self.model = model
        if model is not None:
            self.attach(model)

    def attach(self, model: nn.Module) -> MCDropout:
        drops = [m for m in model.modules() if isinstance(m, nn.Dropout)]
        if not drops or all(m.p == 0 for m in drops):
            raise ValueError("MC-Dropout needs a model with dropout rate > 0 (set "
                             "perception.dropout)")
        self.model = model
        return self

    def min_disparity(self) -> float:
        return float(getattr(self.model, "min_disparity", 0.25))

    def disparity_samples(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        if self.model is None:
            raise RuntimeError("MCDropout: no model attached")
        model = self.model.eval()
        for m in model.modules():
            if isinstance(m, nn.Dropout):
                m.train()
        if self.seed is not None:
            torch.manual_seed(self.seed)
        s, b = self.samples, left.shape[0]
        try:
            with torch.no_grad():
                if self.parallel:
                    out = model(left.repeat(s, 1, 1, 1), right.repeat(s, 1, 1, 1))
                    return out.view(s, b, *out.shape[1:])
                return torch.stack([model(left, right) for _ in range(s)])
        finally:
            model.eval()


class MCDropoutMethod(SamplingMethod):
    """MC-Dropout as a method: F itself (member 0) with its dropout on, ``samples`` passes."""

    name = "MCDropout"
    key = "mc"

    def __init__(self, samples: Count = 3, uncalibrated_sigma_m: Positive = 0.1,
                 seed: Size | None = None, parallel: bool = True) -> None:
        super().__init__(uncalibrated_sigma_m, parallel)
        if samples < 2:
            raise ValueError(f"mc_dropout.samples must be >= 2 (a variance needs two), got "
                             f"{samples}")
        self.samples, self.seed = int(samples), seed

    def build_sampler(self, members: list[nn.Module]) -> MCDropout:
        return MCDropout(members[0], samples=self.samples, seed=self.seed,
                         parallel=self.parallel)

    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        return {"runner": f"{__name__}.MCDropoutMethod.cost_runner",
                "stereo": str(stage.stereo_files()[0]), "samples": self.samples,
                "parallel": self.parallel}

    @staticmethod
    def cost_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, torch.Tensor],
                    device: str) -> Runner | None:
        """``total``: the S dropout samples and the combination. ``uncertainty``: what it
        costs beyond F's one pass: S-1 more dropout samples, combined with F's disparity
        (given) as the first, as the Ensemble's extra counts F as member 0."""
        from ipr_exp.perception.stereo_net_loading import load_stereo_net

        if mode not in ("total", "uncertainty"):
            return None
        s = int(recipe["samples"])
        left, right, fxb = inputs["left"], inputs["right"], float(inputs["fx_baseline"])
        mc = MCDropout(load_stereo_net(Path(recipe["stereo"])).to(device),
                       samples=s if mode == "total" else s - 1,
                       parallel=bool(recipe["parallel"]))
        if mode == "total":
            return lambda: mc.moments(left, right, fxb)
        return lambda: mc.moments_with(inputs["disp"], left, right, fxb)
