"""NLL calibration of sigma_h, the per-model output variance hyper-parameter.

The paper tunes sigma_h "to optimize for the negative log likelihood (NLL) on the
training data". With e_i the depth error of the mixture mean against ground truth and
v_i the variance of the member means at pixel i, the NLL of sigma_h is

    NLL(s) = mean_i [ 1/2 log(2 pi (s^2 + v_i)) + e_i^2 / (2 (s^2 + v_i)) ].

When every v_i is 0 the minimiser is closed form, s^2 = mean(e^2). Otherwise NLL(s) has
no closed-form minimiser; it is smooth in log s, so a bounded 1-D search over log s
(scipy's Brent method, bounds [1 mm, 100 m]) finds it. Pixels are subsampled with a
fixed stride (no randomness) to at most ``max_pixels``.

The uncalibrated baselines use sigma_h = ``uncalibrated_sigma_m`` (default 0.1 m, in
``conf/baseline/*.yaml``): a value one would pick without looking at data, about the
depth resolution of a good stereo estimate at a few metres. Any fixed value that ignores
how wrong the net is away from those few metres makes the baselines overconfident there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

LOG_BOUNDS = (math.log(1e-3), math.log(100.0))


def gaussian_nll(errors: np.ndarray, var_means: np.ndarray, sigma_h: float) -> float:
    """Mean NLL of ``errors`` under N(0, sigma_h^2 + var_means)."""
    var = sigma_h ** 2 + var_means
    return float(np.mean(0.5 * np.log(2 * np.pi * var) + errors ** 2 / (2 * var)))


def fit_sigma_h(errors: np.ndarray, var_means: np.ndarray | None = None,
                max_pixels: int = 2_000_000) -> float:
    """sigma_h minimising the NLL of the observed errors (finite pixels only)."""
    e = np.asarray(errors, dtype=np.float64).ravel()
    v = (np.zeros_like(e) if var_means is None
         else np.asarray(var_means, dtype=np.float64).ravel())
    if v.shape != e.shape:
        raise ValueError(f"fit_sigma_h: errors {e.shape} and variances {v.shape} differ")
    ok = np.isfinite(e) & np.isfinite(v)
    e, v = e[ok], v[ok]
    if e.size == 0:
        raise ValueError("fit_sigma_h: no finite errors to calibrate on")
    if e.size > max_pixels:
        step = int(math.ceil(e.size / max_pixels))
        e, v = e[::step], v[::step]
    if not v.any():
        return float(max(math.sqrt(np.mean(e ** 2)), math.exp(LOG_BOUNDS[0])))
    res = minimize_scalar(lambda ls: gaussian_nll(e, v, math.exp(ls)), bounds=LOG_BOUNDS,
                          method="bounded", options={"xatol": 1e-5})
    return float(math.exp(res.x))
