"""Deep Ensembles (Lakshminarayanan et al.): N nets trained from different seeds
(initialisation and data order), dropout off at inference."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ipr_exp.baselines.sampling import SamplingBaseline


class Ensemble(SamplingBaseline):
    """N independently trained copies of one architecture; one deterministic pass each."""

    name = "Ensemble"

    def __init__(self, models: Sequence[nn.Module] | None = None, members: int = 3,
                 uncalibrated_sigma_m: float = 0.1) -> None:
        super().__init__(uncalibrated_sigma_m)
        if members < 2:
            raise ValueError(f"ensemble.members must be >= 2, got {members}")
        self.members = int(members)
        self.models: list[nn.Module] = []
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
        return self

    def min_disparity(self) -> float:
        return float(getattr(self.models[0], "min_disparity", 0.25))

    def disparity_samples(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        if not self.models:
            raise RuntimeError("Ensemble: no models attached")
        with torch.no_grad():
            return torch.stack([m.eval()(left, right) for m in self.models])
