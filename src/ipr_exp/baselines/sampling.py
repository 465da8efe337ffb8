"""The common part of MC-Dropout and Ensembles: S disparity samples -> depth Gaussian.

A baseline is a wrapper around the unchanged perception model (as in torch-uncertainty):
it only decides how the samples are drawn. Depth samples are formed first (depth is what
is evaluated), then combined by :mod:`ipr_exp.baselines.mixture`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch

from ipr_exp.baselines.mixture import mixture_moments, mixture_sigma
from ipr_exp.introspection.distributions import Gaussian
from ipr_exp.perception.stereo_tensors import check_pair_tensors, disparity_to_depth


class SamplingBaseline(ABC):
    """B: stereo pair -> (depth estimate, Gaussian error distribution)."""

    name = "sampling"

    def __init__(self, uncalibrated_sigma_m: float = 0.1) -> None:
        if uncalibrated_sigma_m <= 0:
            raise ValueError(f"uncalibrated_sigma_m must be positive, got "
                             f"{uncalibrated_sigma_m}")
        self.uncalibrated_sigma_m = float(uncalibrated_sigma_m)
        self.sigma_h: float | None = None  # set by calibration

    @abstractmethod
    def disparity_samples(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """(S, B, H, W) disparities."""

    @abstractmethod
    def min_disparity(self) -> float: ...

    @torch.no_grad()
    def samples_and_moments(self, left: torch.Tensor, right: torch.Tensor, fx_baseline: float
                            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The (S, B, H, W) disparity samples, and :meth:`moments` of their depths."""
        check_pair_tensors(left, right)
        disp = self.disparity_samples(left, right)
        depth = disparity_to_depth(disp, fx_baseline, self.min_disparity())
        return (disp, *mixture_moments(depth))

    def moments(self, left: torch.Tensor, right: torch.Tensor,
                fx_baseline: float) -> tuple[torch.Tensor, torch.Tensor]:
        """Depth mean of the samples and the variance of the sample means (B, H, W)."""
        _, mu, var = self.samples_and_moments(left, right, fx_baseline)
        return mu, var

    def predict(self, left: torch.Tensor, right: torch.Tensor, fx_baseline: float,
                calibrated: bool = True) -> tuple[torch.Tensor, Gaussian]:
        mu, var = self.moments(left, right, fx_baseline)
        return mu, Gaussian(mixture_sigma(var, self.sigma(calibrated)))

    def sigma(self, calibrated: bool) -> float:
        """sigma_h: the NLL-calibrated value, or the fixed uncalibrated default."""
        if not calibrated:
            return self.uncalibrated_sigma_m
        if self.sigma_h is None:
            raise RuntimeError(f"{self.name}: not calibrated; run calibration.fit_sigma_h "
                               "on the training data first")
        return self.sigma_h
