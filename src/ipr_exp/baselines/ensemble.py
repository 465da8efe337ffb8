"""Deep Ensembles (Lakshminarayanan et al.): N nets trained from different seeds
(initialisation and data order), dropout off at inference."""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.func import functional_call, stack_module_state, vmap

from ipr_exp.baselines.sampling import SamplingBaseline, SamplingMethod
from ipr_exp.contracts.ranges import Positive
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.methods.base import MethodStage, Runner


class Ensemble(SamplingBaseline):
    """N independently trained copies of one architecture; one deterministic pass each.

    ``parallel`` (default) runs the N members as one vectorised pass (torch.func's
    model-ensembling recipe: the members' weights stacked, ``vmap`` over them), as one
    would on a GPU; time and memory grow linearly with N. ``parallel=False`` runs the
    members one after another (peak memory of one pass). Both give the same numbers.
    The stacked weights are a snapshot taken when the models are attached: re-attach
    after changing a member's weights.
    """

    name = "Ensemble"

    def __init__(self, models: Sequence[nn.Module] | None = None, members: int = 3,
                 parallel: bool = True) -> None:
        if members < 1:  # one member is a sampler too (the cost's extra members); the
            raise ValueError(f"Ensemble: members must be >= 1, got {members}")  # method: 2
        self.members, self.parallel = int(members), bool(parallel)
        self.models: list[nn.Module] = []
        self._vectorised: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None
        if models is not None:
            self.attach(models)

    def attach(self, models: Sequence[nn.Module]) -> Ensemble:
        models = list(models)
        if len(models) != self.members:
            raise ValueError(f"Ensemble: config asks for {self.members} members, got "
                             f"{len(models)} models")
        if len({id(m) for m in models}) != len(models):
            raise ValueError("Ensemble: members must be distinct models")
        self.models = [m.eval() for m in models]
        self._vectorised = self._stack(self.models) if self.parallel else None
        return self

    @staticmethod
    def _stack(models: list[nn.Module]) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
        kinds = {(type(m), tuple(sorted(getattr(m, "hparams_dict", {}).items())))
                 for m in models}
        if len(kinds) != 1:
            raise ValueError("Ensemble: parallel members must share one architecture "
                             "(same class and constructor arguments); set "
                             "ensemble.parallel=false to run different ones")
        with torch.no_grad():
            params, buffers = stack_module_state(models)
        params = {k: v.detach() for k, v in params.items()}
        base = copy.deepcopy(models[0]).to("meta")

        def one(p: dict, b: dict, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
            return functional_call(base, (p, b), (left, right))

        batched = vmap(one, in_dims=(0, 0, None, None))
        return lambda left, right: batched(params, buffers, left, right)

    def min_disparity(self) -> float:
        return float(getattr(self.models[0], "min_disparity", 0.25))

    def disparity_samples(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        if not self.models:
            raise RuntimeError("Ensemble: no models attached")
        with torch.no_grad():
            if self._vectorised is not None:
                return self._vectorised(left, right)
            return torch.stack([m.eval()(left, right) for m in self.models])


class EnsembleMethod(SamplingMethod):
    """The Deep Ensemble as a method: all of F's N trained members (member 0 is F); each
    member's own accuracy goes to perception_accuracy.csv as ``Ensemble member k``."""

    name = "Ensemble"
    key = "ens"

    def __init__(self, uncalibrated_sigma_m: Positive = 0.1, parallel: bool = True) -> None:
        super().__init__(uncalibrated_sigma_m, parallel)

    def build_sampler(self, members: list[nn.Module]) -> Ensemble:
        if len(members) < 2:
            raise ValueError(f"Ensemble: stereo_uncertainty.stereo_members must be >= 2 for "
                             f"an ensemble, got {len(members)}")
        return Ensemble(members, members=len(members), parallel=self.parallel)

    def sample_accuracy(self, frames: dict, sl: slice, disp: torch.Tensor,
                        accuracy: dict[str, AccuracyAccumulator]) -> None:
        for m, d in enumerate(disp.numpy()):
            acc = accuracy.setdefault(f"Ensemble member {m}",
                                      AccuracyAccumulator(self.max_depth_m, self.threshold_m))
            for j, i in enumerate(range(*sl.indices(len(frames["left"])))):
                acc.add(d[j], frames["depth"][i], float(frames["fxb"][i]))

    def cost_recipe(self, stage: MethodStage) -> dict[str, Any]:
        return {"runner": f"{__name__}.EnsembleMethod.cost_runner",
                "stereo": [str(p) for p in stage.stereo_files()], "parallel": self.parallel}

    @staticmethod
    def cost_runner(recipe: dict[str, Any], mode: str, inputs: dict[str, torch.Tensor],
                    device: str) -> Runner | None:
        """``total``: the N members' pass and the combination. ``uncertainty``: what it
        costs beyond F's one pass (F is member 0): members 1..N-1, combined with F's
        disparity (given)."""
        from ipr_exp.perception.stereo_net_loading import load_stereo_net

        if mode not in ("total", "uncertainty"):
            return None
        files = recipe["stereo"] if mode == "total" else recipe["stereo"][1:]
        nets = [load_stereo_net(Path(p)).to(device) for p in files]
        ens = Ensemble(nets, members=len(nets), parallel=bool(recipe["parallel"]))
        left, right, fxb = inputs["left"], inputs["right"], float(inputs["fx_baseline"])
        if mode == "total":
            return lambda: ens.moments(left, right, fxb)
        return lambda: ens.moments_with(inputs["disp"], left, right, fxb)
