"""Combining sampled networks as a uniformly weighted Gaussian mixture (paper, section
"Introspective Perception vs. Approximate Bayesian Inference").

Each member i predicts N(mu_i, sigma_h^2), sigma_h the per-model output variance
hyper-parameter. The mixture is approximated by one Gaussian with

    mu_ens      = 1/N sum_i mu_i
    sigma_ens^2 = 1/N sum_i (sigma_h^2 + mu_i^2) - mu_ens^2 = sigma_h^2 + Var_i(mu_i)

(population variance of the means, ddof = 0).
"""

from __future__ import annotations

import torch


def mixture_moments(means: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, ...) member means -> (mean of the means, variance of the means)."""
    if means.shape[0] < 1:
        raise ValueError("mixture_moments: need at least one member")
    mu = means.mean(dim=0)
    var = (means - mu).pow(2).mean(dim=0)
    return mu, var


def mixture_sigma(var_means: torch.Tensor, sigma_h: float) -> torch.Tensor:
    """sigma_ens = sqrt(sigma_h^2 + Var_i(mu_i))."""
    if sigma_h <= 0:
        raise ValueError(f"sigma_h must be positive, got {sigma_h}")
    return torch.sqrt(var_means + float(sigma_h) ** 2)
