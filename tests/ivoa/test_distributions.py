"""The shared error distributions: densities integrate to 1, closed-form p_failure."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.integrate import quad

from ipr_exp.contracts.distributions import Gaussian, Piecewise


@pytest.mark.parametrize("sigma", [0.05, 0.4, 2.0])
def test_gaussian_density_integrates_to_one(sigma: float) -> None:
    g = Gaussian(sigma)
    total, _ = quad(lambda x: float(g.pdf(x)), -12 * sigma, 12 * sigma, limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)
    x = np.linspace(-3, 3, 7) * sigma
    assert np.allclose(g.nll(x), -np.log(g.pdf(x)))
    assert np.isfinite(g.nll(1e3))  # closed form: no underflow far in the tail


def test_gaussian_p_failure_closed_form_and_torch() -> None:
    sigma = np.array([0.2, 0.5, 1.0, 3.0])
    g = Gaussian(sigma)
    expected = [1 - math.erf(1 / (math.sqrt(2) * s)) for s in sigma]
    assert np.allclose(g.p_failure(1.0), expected)
    # Monte Carlo agrees with the closed form.
    rng = np.random.default_rng(0)
    e = rng.normal(0, 0.5, 200_000)
    assert (np.abs(e) > 1.0).mean() == pytest.approx(float(Gaussian(0.5).p_failure(1.0)),
                                                     abs=3e-3)
    gt = Gaussian(torch.tensor(sigma))
    assert torch.allclose(gt.p_failure(torch.tensor(1.0)), torch.tensor(expected,
                                                                       dtype=torch.float64))
    assert isinstance(gt.nll(torch.zeros(4)), torch.Tensor)
    with pytest.raises(ValueError, match="sigma"):
        Gaussian(0.0)


def _piecewise(p: tuple[float, float, float, float], alpha: float = 0.5,
               r_max: float = 10.0) -> Piecewise:
    tp, tn, fp, fn = p
    return Piecewise.from_probs(np.float64(tp), np.float64(tn), np.float64(fp), np.float64(fn),
                                alpha, r_max)


@pytest.mark.parametrize("p", [(0.25, 0.25, 0.25, 0.25), (0.1, 0.8, 0.05, 0.05),
                               (0.0, 0.0, 1.0, 0.0)])
def test_piecewise_density_integrates_to_one(p: tuple[float, float, float, float]) -> None:
    d = _piecewise(p)
    total = sum(quad(lambda x: float(d.pdf(x)), a, b)[0]
                for a, b in ((-10, -0.5), (-0.5, 0.5), (0.5, 10)))
    assert total == pytest.approx(1.0, abs=1e-9)
    assert float(d.pdf(-10.5)) == 0.0 and float(d.pdf(10.5)) == 0.0
    assert float(d.pdf(-3.0)) == pytest.approx(p[2] / 9.5)   # FP: estimate too close
    assert float(d.pdf(3.0)) == pytest.approx(p[3] / 9.5)    # FN: estimate too far
    assert float(d.pdf(0.5)) == pytest.approx((p[0] + p[1]) / 1.0)


def test_piecewise_p_failure_closed_form() -> None:
    d = _piecewise((0.3, 0.4, 0.2, 0.1), alpha=0.5, r_max=10.0)
    # tau >= alpha: the tails beyond tau.
    assert float(d.p_failure(1.0)) == pytest.approx((0.2 + 0.1) * 9.0 / 9.5)
    assert float(d.p_failure(0.5)) == pytest.approx(0.3)
    # tau < alpha: all tail mass plus the central part outside [-tau, tau].
    assert float(d.p_failure(0.25)) == pytest.approx(0.3 + 0.7 * 0.5)
    assert float(d.p_failure(0.0)) == pytest.approx(1.0)
    assert float(d.p_failure(12.0)) == 0.0
    # Numerical integration agrees for a grid of thresholds.
    for tau in (0.1, 0.7, 4.0):
        num = 1 - quad(lambda x: float(d.pdf(x)), -tau, tau, points=[-0.5, 0.5])[0]
        assert float(d.p_failure(tau)) == pytest.approx(num, abs=1e-9)
    assert np.isinf(d.nll(11.0))


def test_piecewise_vectorised_numpy_and_torch() -> None:
    probs = np.array([[0.7, 0.1, 0.1, 0.1], [0.1, 0.1, 0.4, 0.4]])
    d = Piecewise.from_probs(probs[:, 0], probs[:, 1], probs[:, 2], probs[:, 3], 0.5, 10.0)
    assert d.p_failure(1.0).shape == (2,)
    assert d.p_failure(1.0)[1] > d.p_failure(1.0)[0]
    t = torch.tensor(probs)
    dt = Piecewise.from_probs(t[:, 0], t[:, 1], t[:, 2], t[:, 3], 0.5, 10.0)
    assert torch.allclose(dt.p_failure(torch.tensor(1.0)),
                          torch.as_tensor(d.p_failure(1.0)))
    assert np.allclose(dt.nll(torch.tensor([0.0, -2.0])).numpy(), d.nll(np.array([0.0, -2.0])))


def test_piecewise_rejects_unnormalised_parameters() -> None:
    with pytest.raises(ValueError, match="integrate"):
        Piecewise(0.1, 0.1, 0.1, alpha=0.5, r_max=10.0)
    with pytest.raises(ValueError, match="alpha"):
        Piecewise(0.0, 1.0, 0.0, alpha=12.0, r_max=10.0)


def test_every_family_can_be_masked_and_ranked() -> None:
    """FailurePrediction.score works on any family: masked() keeps the chosen estimates in
    order, spread() ranks them (Piecewise: its standard deviation, checked numerically)."""
    from ipr_exp.contracts.distributions import Gaussian, HuberReprojection, Piecewise

    mask = np.array([True, False, True])
    g = Gaussian(np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(g.masked(mask).spread(), [1.0, 3.0])
    pw = Piecewise.from_probs(np.array([0.7, 0.1, 0.2]), np.array([0.1, 0.1, 0.1]),
                              np.array([0.1, 0.7, 0.1]), np.array([0.1, 0.1, 0.6]),
                              alpha=np.array([0.5, 0.5, 1.0]), r_max=20.0)
    x = np.linspace(-20, 20, 400_001)
    for i in range(3):
        dens = pw.masked(np.arange(3) == i).pdf(x[:, None])[:, 0]
        mean = np.trapezoid(x * dens, x)
        std = np.sqrt(np.trapezoid((x - mean) ** 2 * dens, x))
        assert pw.spread()[i] == pytest.approx(std, rel=1e-3)
    assert pw.masked(mask).spread().shape == (2,)
    h = HuberReprojection(np.array([2.8, 0.5, 1.0]))
    assert list(np.argsort(h.spread())) == [0, 2, 1]  # the lowest threshold is least sure
    np.testing.assert_array_equal(h.masked(mask).threshold, [2.8, 1.0])
