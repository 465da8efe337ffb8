"""The shared error-distribution family: what every introspection function outputs.

ARCHITECTURE.md section 1: evaluation code never special-cases a method; it only calls
``nll(error)`` and ``p_failure(threshold)`` on an :class:`ErrorDistribution`. Parameters
and arguments may be numpy arrays or torch tensors (broadcast together); results follow
the type of the inputs.

Errors are *signed* depth errors ``x = estimated - actual`` (metres), as in the paper:
a negative error (estimate too close) is a false positive obstacle, a positive error
(estimate too far) a false negative.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import torch

Array = Any  # np.ndarray | torch.Tensor | float

_LOG_2PI = math.log(2.0 * math.pi)


def _is_torch(*xs: Array) -> bool:
    return any(isinstance(x, torch.Tensor) for x in xs)


def _as(x: Array, like_torch: bool) -> Array:
    if like_torch:
        return x if isinstance(x, torch.Tensor) else torch.as_tensor(x, dtype=torch.float64)
    return np.asarray(x, dtype=np.float64)


class ErrorDistribution(ABC):
    """A predicted distribution of the signed error of a perception function's output."""

    @abstractmethod
    def pdf(self, error: Array) -> Array:
        """Probability density of ``error``."""

    @abstractmethod
    def p_failure(self, threshold: Array) -> Array:
        """P(|error| > threshold): the probability that the estimate is a failure."""

    def nll(self, error: Array) -> Array:
        """Negative log density of the observed error (inf where the density is 0)."""
        p = self.pdf(error)
        if isinstance(p, torch.Tensor):
            return -torch.log(p)
        with np.errstate(divide="ignore"):
            return -np.log(p)

    def masked(self, mask: np.ndarray) -> ErrorDistribution:
        """The distributions of the estimates where ``mask`` holds, flattened in C order:
        evaluation scores only the pixels in range, whatever the family."""
        raise NotImplementedError(f"{type(self).__name__} has no masked()")

    def spread(self) -> Array:
        """A per-estimate uncertainty that orders estimates from sure to unsure (the
        sparsification curves remove the least sure first)."""
        raise NotImplementedError(f"{type(self).__name__} has no spread()")


class Gaussian(ErrorDistribution):
    """Zero-mean Gaussian N(0, sigma^2): MC-Dropout, Ensembles and the pixel-wise IPr.

    p_failure(tau) = 1 - erf(tau / (sqrt(2) sigma)) (REFERENCE.md section 2).
    """

    def __init__(self, sigma: Array) -> None:
        t = _is_torch(sigma)
        self.sigma = _as(sigma, t)
        if (self.sigma <= 0).any():
            raise ValueError("Gaussian: sigma must be positive")

    def pdf(self, error: Array) -> Array:
        t = _is_torch(error, self.sigma)
        e, s = _as(error, t), _as(self.sigma, t)
        lib = torch if t else np
        return lib.exp(-0.5 * (e / s) ** 2) / (s * math.sqrt(2.0 * math.pi))

    def nll(self, error: Array) -> Array:
        # Closed form: stable where the density underflows.
        t = _is_torch(error, self.sigma)
        e, s = _as(error, t), _as(self.sigma, t)
        lib = torch if t else np
        return 0.5 * _LOG_2PI + lib.log(s) + 0.5 * (e / s) ** 2

    def p_failure(self, threshold: Array) -> Array:
        t = _is_torch(threshold, self.sigma)
        tau, s = _as(threshold, t), _as(self.sigma, t)
        if t:
            return 1.0 - torch.erf(tau / (math.sqrt(2.0) * s))
        from scipy.special import erf

        return 1.0 - erf(tau / (math.sqrt(2.0) * s))

    def masked(self, mask: np.ndarray) -> Gaussian:
        return Gaussian(self.sigma[mask])

    def spread(self) -> Array:
        return self.sigma


class Piecewise(ErrorDistribution):
    """The paper's piecewise-constant error distribution of the patch classifier (IVOA).

    Density of the signed error x = estimated - actual depth (paper, section
    "Learning Distribution of Error in Depth Estimates")::

        theta_FP   for -R_max <  x < -alpha    (estimate too close: false positive)
        theta_T    for -alpha <= x <= alpha    (true positive / true negative)
        theta_FN   for  alpha <  x <  R_max    (estimate too far: false negative)
        0          elsewhere

    From the classifier's class probabilities: theta_FP = p_FP / (R_max - alpha),
    theta_FN = p_FN / (R_max - alpha), theta_T = (p_TP + p_TN) / (2 alpha), so the
    density integrates to p_FP + p_FN + p_TP + p_TN = 1. The constructor checks that.
    """

    def __init__(self, theta_FP: Array, theta_T: Array, theta_FN: Array,  # noqa: N803
                 alpha: Array, r_max: float) -> None:
        t = _is_torch(theta_FP, theta_T, theta_FN, alpha)
        a = np.asarray(alpha.detach().cpu() if isinstance(alpha, torch.Tensor) else alpha,
                       dtype=np.float64)
        if not ((a > 0) & (a < r_max)).all():
            raise ValueError(f"Piecewise: need 0 < alpha < r_max, got alpha in "
                             f"[{a.min()}, {a.max()}], r_max {r_max}")
        self.theta_FP, self.theta_T, self.theta_FN = (
            _as(theta_FP, t), _as(theta_T, t), _as(theta_FN, t))
        # alpha may vary per estimate (the labels' tolerance max(0.5 m, 0.1 * depth)).
        self.alpha = float(a) if a.ndim == 0 else _as(alpha, t)
        self.r_max = float(r_max)
        for name, v in (("theta_FP", self.theta_FP), ("theta_T", self.theta_T),
                        ("theta_FN", self.theta_FN)):
            if (v < 0).any():
                raise ValueError(f"Piecewise: {name} must be non-negative")
        total = ((self.theta_FP + self.theta_FN) * (self.r_max - self.alpha)
                 + self.theta_T * 2 * self.alpha)
        if (abs(total - 1.0) > 1e-4).any():
            raise ValueError("Piecewise: densities do not integrate to 1 "
                             "(use Piecewise.from_probs with class probabilities)")

    @classmethod
    def from_probs(cls, p_tp: Array, p_tn: Array, p_fp: Array, p_fn: Array,
                   alpha: Array, r_max: float) -> Piecewise:
        """Build from the classifier's class probabilities (paper's parameterisation)."""
        return cls(theta_FP=p_fp / (r_max - alpha), theta_T=(p_tp + p_tn) / (2 * alpha),
                   theta_FN=p_fn / (r_max - alpha), alpha=alpha, r_max=r_max)

    def _lib(self, *xs: Array) -> tuple[bool, Any]:
        t = _is_torch(self.theta_T, *xs)
        return t, (torch if t else np)

    def pdf(self, error: Array) -> Array:
        t, lib = self._lib(error)
        x = _as(error, t)
        fp, tt, fn = (_as(v, t) for v in (self.theta_FP, self.theta_T, self.theta_FN))
        zero = lib.zeros_like(x * tt)
        out = lib.where((x > -self.r_max) & (x < -self.alpha), fp + zero, zero)
        out = lib.where((x >= -self.alpha) & (x <= self.alpha), tt + zero, out)
        return lib.where((x > self.alpha) & (x < self.r_max), fn + zero, out)

    def p_failure(self, threshold: Array) -> Array:
        """P(|x| > tau), closed form: the area of the density outside [-tau, tau]."""
        t, lib = self._lib(threshold)
        tau = _as(threshold, t)
        fp, tt, fn = (_as(v, t) for v in (self.theta_FP, self.theta_T, self.theta_FN))
        a, r = self.alpha, self.r_max
        tails_in = lib.clip(r - lib.clip(tau, a, None), 0, None)       # width of each tail > tau
        central = 2 * lib.clip(a - lib.clip(tau, 0, None), 0, None)  # central part outside tau
        return (fp + fn) * tails_in + tt * central

    def masked(self, mask: np.ndarray) -> Piecewise:
        alpha = self.alpha if np.ndim(self.alpha) == 0 else self.alpha[mask]
        return Piecewise(self.theta_FP[mask], self.theta_T[mask], self.theta_FN[mask],
                         alpha, self.r_max)

    def spread(self) -> Array:
        """The density's standard deviation (its three uniform pieces' moments)."""
        t, lib = self._lib()
        a, r = self.alpha, self.r_max
        fp, tt, fn = (_as(v, t) for v in (self.theta_FP, self.theta_T, self.theta_FN))
        # per piece: mass * mean, mass * second moment (uniform on [lo, hi])
        tail = (r - a)
        mean = (fn - fp) * tail * (r + a) / 2
        second = (fp + fn) * tail * (r * r + r * a + a * a) / 3 + tt * 2 * a * (a * a) / 3
        return lib.sqrt(lib.clip(second - mean * mean, 0, None))

    def p_classes(self) -> dict[str, Array]:
        """Probability mass of each piece: FP, T (= TP + TN) and FN."""
        width = self.r_max - self.alpha
        return {"FP": self.theta_FP * width, "T": self.theta_T * 2 * self.alpha,
                "FN": self.theta_FN * width}


#: Smallest Huber threshold a cost can give (c -> 1 would give 0, and a Huber kernel needs a
#: positive threshold): below it every residual is in the linear tail anyway.
MIN_HUBER_THRESHOLD = 1e-3


def _lower_incomplete_gamma(t: bool) -> Any:
    """The regularised lower incomplete gamma P(a, x), for numpy or torch."""
    if t:
        def p(a: float, x: torch.Tensor) -> torch.Tensor:
            return torch.special.gammainc(torch.full_like(x, a), x)

        return p
    from scipy.special import gammainc

    return gammainc


class HuberReprojection(ErrorDistribution):
    """IV-SLAM's error distribution: a feature's reprojection error under the Huber loss
    whose threshold delta the predicted cost sets (REFERENCE.md section 3).

    The error is r = sqrt(chi2) >= 0, the norm of the edge's whitened residual (pixels over
    the feature's octave sigma). That is the quantity the back end's robust kernel applies
    the Huber loss to and the outlier gate tests (chi2 > 7.815 <=> r > sqrt(7.815)), so
    ``p_failure(theta_max)`` is the predicted probability that the edge is gated out. A
    stereo edge's residual (u_L, u_R, v) has ``dof`` = 3 components: its density is taken
    proportional to exp(-rho_delta(|x|)) over the 3-vector x (Gaussian core, Laplacian
    tails), and r collects the shell of radius r::

        p(r) = r^(k-1) exp(-rho_delta(r)) / N_k(delta),   r >= 0, k = dof
        rho_delta(r) = r^2 / 2 for r <= delta,  delta r - delta^2 / 2 beyond
        N_k(delta) = 2^(k/2-1) Gamma(k/2) P(k/2, delta^2/2)
                     + exp(-delta^2/2) delta^-k (k-1)! sum_{j<k} delta^(2j) / j!

    (P: the regularised lower incomplete gamma; the terms are the core's and the tail's
    mass). As delta -> inf this is the chi distribution with k dof, the error model
    behind ORB-SLAM's squared loss; k = 1 gives the folded one-dimensional Huber density.
    """

    def __init__(self, threshold: Array, dof: int = 3) -> None:
        t = _is_torch(threshold)
        self.threshold = _as(threshold, t)
        if not (self.threshold > 0).all():
            raise ValueError("HuberReprojection: the threshold must be positive")
        if int(dof) != dof or dof < 1:
            raise ValueError(f"HuberReprojection: dof must be a positive integer, got {dof}")
        self.dof = int(dof)

    @classmethod
    def from_cost(cls, cost: Array, theta_max: float, dof: int = 3) -> HuberReprojection:
        """IV-SLAM's rule: delta = theta_max (1 - c) / (1 + c) for the cost c in [0, 1] of
        the feature's pixel, floored at :data:`MIN_HUBER_THRESHOLD`. c = 0 gives theta_max
        exactly, so ORB-SLAM is this rule with a zero cost map."""
        if _is_torch(cost):
            c = torch.clamp(_as(cost, True), 0.0, 1.0)
            return cls(torch.clamp_min(theta_max * (1.0 - c) / (1.0 + c),
                                       MIN_HUBER_THRESHOLD), dof)
        c = np.clip(np.asarray(cost, np.float64), 0.0, 1.0)
        return cls(np.maximum(theta_max * (1.0 - c) / (1.0 + c), MIN_HUBER_THRESHOLD), dof)

    def _core_mass(self, x: Array, t: bool) -> Array:
        """2^(k/2-1) Gamma(k/2) P(k/2, x^2/2): the integral of r^(k-1) exp(-r^2/2) on [0, x]."""
        p = _lower_incomplete_gamma(t)
        k = self.dof
        return 2.0 ** (k / 2 - 1) * math.gamma(k / 2) * p(k / 2, x * x / 2)

    def _tail_mass(self, d: Array, x: Array, t: bool) -> Array:
        """The integral of r^(k-1) exp(-(d r - d^2/2)) on [x, inf), for x >= d.

        Gamma(k, y) = (k-1)! exp(-y) sum_{j<k} y^j / j! for integer k, so the exponent
        d^2/2 - d x stays <= -d^2/2 and nothing overflows for a large threshold."""
        lib = torch if t else np
        k = self.dof
        y = d * x
        series = sum(y ** j / math.factorial(j) for j in range(k))
        return lib.exp(d * d / 2 - y) * d ** (-k) * math.factorial(k - 1) * series

    def _log_normaliser(self, t: bool) -> Array:
        d = _as(self.threshold, t)
        lib = torch if t else np
        return lib.log(self._core_mass(d, t) + self._tail_mass(d, d, t))

    def nll(self, error: Array) -> Array:
        # Closed form: stable far in the tail, where the density underflows.
        t = _is_torch(error, self.threshold)
        lib = torch if t else np
        r, d = _as(error, t), _as(self.threshold, t)
        rho = lib.where(r <= d, 0.5 * r * r, d * r - 0.5 * d * d)
        with np.errstate(divide="ignore", invalid="ignore"):
            radial = -(self.dof - 1) * lib.log(lib.abs(r)) if self.dof > 1 else 0.0 * r
            out = radial + rho + self._log_normaliser(t)
        return lib.where(r < 0, lib.full_like(out, math.inf), out)

    def pdf(self, error: Array) -> Array:
        t = _is_torch(error, self.threshold)
        lib = torch if t else np
        return lib.exp(-self.nll(error))

    def p_failure(self, threshold: Array) -> Array:
        """P(r > tau), closed form: the core's mass beyond tau (if tau < delta) plus the tail's."""
        t = _is_torch(threshold, self.threshold)
        lib = torch if t else np
        tau, d = _as(threshold, t), _as(self.threshold, t)
        tau = lib.clip(tau, 0, None) + 0 * d
        d = d + 0 * tau
        tail_from_d = self._tail_mass(d, d, t)
        inside = self._core_mass(d, t) - self._core_mass(lib.minimum(tau, d), t) + tail_from_d
        beyond = self._tail_mass(d, lib.maximum(tau, d), t)
        return lib.where(tau <= d, inside, beyond) / (self._core_mass(d, t) + tail_from_d)

    def masked(self, mask: np.ndarray) -> HuberReprojection:
        return HuberReprojection(self.threshold[mask], self.dof)

    def spread(self) -> Array:
        """Orders features from sure to unsure: a lower threshold is a less trusted one
        (its residuals get the heavier, Laplacian tail), so the spread is 1 / delta."""
        return 1.0 / self.threshold
