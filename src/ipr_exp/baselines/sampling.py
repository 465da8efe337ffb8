"""The common part of MC-Dropout and Ensembles: S disparity samples -> depth Gaussian.

A baseline is a wrapper around the unchanged perception model (as in torch-uncertainty):
it only decides how the samples are drawn. Depth samples are formed first (depth is what
is evaluated), then combined by :mod:`ipr_exp.contracts.mixture`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from torch import nn

from ipr_exp.baselines.calibration import fit_sigma_h
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.contracts.failure import FAILURE_THRESHOLD_M, MAX_DEPTH_M
from ipr_exp.contracts.mixture import mixture_moments, mixture_sigma
from ipr_exp.evaluation.failure_prediction import FailurePrediction
from ipr_exp.evaluation.perception_accuracy import AccuracyAccumulator
from ipr_exp.methods.base import (
    MethodOutput,
    MethodStage,
    PerceiveResult,
    UncertaintyMethod,
    batches,
    frame_tensors,
)
from ipr_exp.perception.stereo_tensors import check_pair_tensors, disparity_to_depth
from ipr_exp.progress import progress

#: frames per inference batch of the samplers (memory grows with S or N times this)
INFERENCE_BATCH = 2


class SamplingBaseline(ABC):
    """B's sampler: stereo pair -> S disparity samples -> depth mean and variance of the
    sample means. Its error distribution (with the calibrated sigma_h) is formed by
    :class:`SamplingMethod`, which knows the pipeline's stages."""

    name = "sampling"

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

    @torch.no_grad()
    def moments_with(self, first: torch.Tensor, left: torch.Tensor, right: torch.Tensor,
                     fx_baseline: float) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`moments` of ``first`` (B, H, W: a disparity already computed, F's) and
        this sampler's samples: what the baseline adds on top of F's pass."""
        disp = torch.cat([first[None].to(left.dtype), self.disparity_samples(left, right)])
        return mixture_moments(disparity_to_depth(disp, fx_baseline, self.min_disparity()))

    def moments(self, left: torch.Tensor, right: torch.Tensor,
                fx_baseline: float) -> tuple[torch.Tensor, torch.Tensor]:
        """Depth mean of the samples and the variance of the sample means (B, H, W)."""
        _, mu, var = self.samples_and_moments(left, right, fx_baseline)
        return mu, var


class SamplingMethod(UncertaintyMethod):
    """A sampling baseline as a method of the experiment: its sampler runs in perceive
    (over the test frames and the calibration frames), sigma_h is NLL-calibrated on the
    training frames in train, and it gives two rows: calibrated and ``-Uncalib``
    (sigma_h = ``uncalibrated_sigma_m``, a value picked without looking at data)."""

    #: prefix of this method's arrays in perceive's files (``<key>_mean``, ``<key>_var``)
    key = "sampling"

    def __init__(self, uncalibrated_sigma_m: float = 0.1, parallel: bool = True) -> None:
        if uncalibrated_sigma_m <= 0:
            raise ValueError(f"{self.name}: uncalibrated_sigma_m must be positive, got "
                             f"{uncalibrated_sigma_m}")
        self.uncalibrated_sigma_m, self.parallel = float(uncalibrated_sigma_m), bool(parallel)
        self.sampler: SamplingBaseline | None = None
        self.max_depth_m, self.threshold_m = MAX_DEPTH_M, FAILURE_THRESHOLD_M

    @abstractmethod
    def build_sampler(self, members: list[nn.Module]) -> SamplingBaseline:
        """The sampler over F's trained members."""

    def prepare(self, stage: MethodStage, members: list[nn.Module], train: dict,
                train_data_id: str) -> None:
        self.sampler = self.build_sampler(members)
        ev = stage.cfg.evaluation
        self.max_depth_m, self.threshold_m = float(ev.max_depth_m), float(ev.threshold_m)

    def sample_accuracy(self, frames: dict, sl: slice, disp: torch.Tensor,
                        accuracy: dict[str, AccuracyAccumulator]) -> None:
        """Accumulate the accuracy of single samples where they are perception functions
        of their own (the Ensemble's members); nothing by default."""

    @torch.no_grad()
    def perceive(self, frames: dict, split: str) -> PerceiveResult:
        if self.sampler is None:
            raise RuntimeError(f"{self.name}: prepare() was not called")
        out: dict[str, list] = {f"{self.key}_mean": [], f"{self.key}_var": []}
        accuracy: dict[str, AccuracyAccumulator] = {}
        n = len(frames["left"])
        for sl in progress(batches(n, INFERENCE_BATCH), f"{self.name} {split}", "batch"):
            left, right, fxb = frame_tensors(frames, sl)
            disp, mu, var = self.sampler.samples_and_moments(left, right, 1.0)
            out[f"{self.key}_mean"].append(mu * fxb)
            out[f"{self.key}_var"].append(var * fxb ** 2)
            if split != "calibration":
                self.sample_accuracy(frames, sl, disp, accuracy)
        arrays = {k: torch.cat(v).numpy().astype(np.float32) for k, v in out.items()}
        return PerceiveResult(arrays, accuracy)

    def fit(self, stage: MethodStage) -> dict[str, Any]:
        """sigma_h by NLL on (a subset of) the training frames, against ground truth: the
        paper calibrates on its training data."""
        data = stage.ctx.load_npz("perceive/calibration.npz", "perceive")
        ev: FailurePrediction = instantiate(stage.cfg.evaluation)
        mean, var = data[f"{self.key}_mean"], data[f"{self.key}_var"]
        ok = ev.in_range(data["depth"], mean)
        return {"sigma_h": fit_sigma_h((mean - data["depth"])[ok], var[ok]),
                "uncalibrated_sigma_m": self.uncalibrated_sigma_m}

    def outputs(self, stage: MethodStage, split: str, data: dict[str, np.ndarray],
                state: dict[str, Any]) -> list[MethodOutput]:
        mean = data[f"{self.key}_mean"]
        var = torch.from_numpy(data[f"{self.key}_var"])
        return [MethodOutput(row, mean, Gaussian(mixture_sigma(var, float(s)).numpy()))
                for row, s in ((self.name, state["sigma_h"]),
                               (f"{self.name}-Uncalib", state["uncalibrated_sigma_m"]))]
