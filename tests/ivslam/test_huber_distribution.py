"""IV-SLAM's error distribution: the cost map -> Huber threshold rule and its density."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.integrate import quad
from scipy.stats import chi

from ipr_exp.contracts.distributions import (
    MIN_HUBER_THRESHOLD,
    ErrorDistribution,
    HuberReprojection,
)
from ipr_exp.perception.vslam.backend import CHI2_STEREO, THETA_MAX_STEREO


def _integral(d: HuberReprojection, lo: float, hi: float = np.inf) -> float:
    """Numerical integral of the density on [lo, hi], split at the Huber threshold."""
    delta = float(d.threshold)
    pieces = [(lo, min(hi, delta)), (max(lo, delta), hi)]
    return sum(quad(lambda r: float(d.pdf(r)), a, b, limit=200)[0]
               for a, b in pieces if b > a)


@pytest.mark.parametrize("dof", [1, 2, 3])
@pytest.mark.parametrize("delta", [MIN_HUBER_THRESHOLD, 0.3, 1.0, THETA_MAX_STEREO, 40.0])
def test_density_integrates_to_one_and_p_failure_matches_integration(
        delta: float, dof: int) -> None:
    d = HuberReprojection(delta, dof)
    assert isinstance(d, ErrorDistribution)
    assert _integral(d, 0.0) == pytest.approx(1.0, abs=1e-7)
    for tau in (0.0, 0.5, 1.0, THETA_MAX_STEREO, 6.0):
        assert float(d.p_failure(tau)) == pytest.approx(_integral(d, tau), abs=1e-7)
    r = np.array([0.1, 0.9, 2.5, 7.0])
    assert np.allclose(d.nll(r), -np.log(d.pdf(r)))
    assert float(d.pdf(-0.5)) == 0.0  # the error is a norm
    assert np.isfinite(d.nll(1e4))  # closed form: no underflow far in the tail


def test_large_threshold_is_the_chi_distribution_of_a_squared_loss() -> None:
    """Without a robust kernel (delta -> inf) r^2 of a 3-dof stereo edge is chi-square(3):
    p_failure(theta_max) is then the outlier gate's 5%."""
    d = HuberReprojection(1e3)
    r = np.linspace(0.05, 6.0, 13)
    assert np.allclose(d.pdf(r), chi(3).pdf(r))
    assert float(d.p_failure(np.sqrt(CHI2_STEREO))) == pytest.approx(0.05, abs=2e-4)


def test_a_higher_cost_predicts_more_gated_edges() -> None:
    d = HuberReprojection.from_cost(np.array([0.0, 0.3, 0.7, 0.95]), THETA_MAX_STEREO)
    p = d.p_failure(THETA_MAX_STEREO)
    assert np.all(np.diff(p) > 0)


def test_from_cost_is_the_ivslam_rule_bit_for_bit() -> None:
    """The thresholds SLAM uses: theta_max (1 - c) / (1 + c) on the clipped cost, floored;
    c = 0 (no cost map: ORB-SLAM) gives theta_max exactly."""
    cost = np.array([-0.2, 0.0, 0.1, 0.5, 0.999999, 1.0, 1.7])
    c = np.clip(cost, 0.0, 1.0)
    expected = np.maximum(THETA_MAX_STEREO * (1.0 - c) / (1.0 + c), MIN_HUBER_THRESHOLD)
    got = HuberReprojection.from_cost(cost, THETA_MAX_STEREO).threshold
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(HuberReprojection.from_cost(np.zeros(5), THETA_MAX_STEREO)
                                  .threshold, np.full(5, THETA_MAX_STEREO))
    assert float(HuberReprojection.from_cost(0.5, THETA_MAX_STEREO).threshold) == \
        pytest.approx(THETA_MAX_STEREO / 3)


def test_torch_inputs_give_torch_results() -> None:
    cost = np.array([0.0, 0.4, 0.9])
    dn = HuberReprojection.from_cost(cost, THETA_MAX_STEREO)
    dt = HuberReprojection.from_cost(torch.tensor(cost), THETA_MAX_STEREO)
    assert isinstance(dt.threshold, torch.Tensor)
    r = np.array([0.5, 2.0, 4.0])
    assert torch.allclose(dt.nll(torch.tensor(r)), torch.from_numpy(dn.nll(r)))
    assert torch.allclose(dt.p_failure(torch.tensor(1.5)),
                          torch.from_numpy(np.asarray(dn.p_failure(1.5))))


def test_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="positive"):
        HuberReprojection(0.0)
    with pytest.raises(ValueError, match="dof"):
        HuberReprojection(1.0, dof=0)
