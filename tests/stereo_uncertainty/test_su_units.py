"""Unit tests on hand-made tensors: mixture, p(failure), macro metrics, calibration,
SGA against a naive loop, MC-Dropout / Ensemble sampling, and bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.special import erf

from ipr_exp.baselines.calibration import fit_sigma_h
from ipr_exp.baselines.ensemble import Ensemble
from ipr_exp.baselines.mc_dropout import MCDropout
from ipr_exp.contracts.checkpoints import CheckpointMismatchError, load_net_checkpoint
from ipr_exp.contracts.distributions import Gaussian
from ipr_exp.contracts.mixture import mixture_moments, mixture_sigma
from ipr_exp.evaluation.failure_prediction import FailurePrediction
from ipr_exp.introspection.pixel_net import PixelNetModule, ensemble_gaussian
from ipr_exp.perception.guided_aggregation import _sga_scan, lga, normalise_sga_weights, sga
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_tensors import StereoInputError, disparity_to_depth
from ipr_exp.perception.trained_stereo import StereoNetDepth
from ipr_exp.training.stereo_module import StereoNetModule

TINY = dict(max_disp=8, channels=4, cost_channels=2, dropout=0.3, downsample=4)


def test_mixture_moments_match_the_papers_formula() -> None:
    means = torch.tensor([[1.0, 2.0], [3.0, 2.0], [8.0, 2.0]])
    sigma_h = 0.5
    mu, var = mixture_moments(means)
    expect_mu = means.mean(0)
    # sigma_ens^2 = 1/N sum (sigma^2 + mu_i^2) - mu_ens^2
    expect_var = (sigma_h ** 2 + means ** 2).mean(0) - expect_mu ** 2
    assert torch.allclose(mu, torch.tensor([4.0, 2.0]))
    assert torch.allclose(mixture_sigma(var, sigma_h) ** 2, expect_var)
    assert torch.allclose(mixture_sigma(var, sigma_h)[1], torch.tensor(sigma_h))


def test_p_failure_is_the_closed_form() -> None:
    sigma = np.array([0.05, 0.3, 1.0, 2.5])
    ev = FailurePrediction(threshold_m=1.0)
    p = ev.p_failure(Gaussian(sigma))
    np.testing.assert_allclose(p, 1 - erf(1.0 / (math.sqrt(2) * sigma)), rtol=1e-12)
    # and it is P(|e| > tau) of the Gaussian: Monte Carlo check at sigma = 1
    e = np.random.default_rng(0).normal(0, 1.0, 200_000)
    assert abs((np.abs(e) > 1.0).mean() - p[2]) < 0.005


def test_never_predicting_failure_gives_the_papers_corner_case() -> None:
    rng = np.random.default_rng(1)
    errors = rng.normal(0, 0.2, 10_000)
    r = 0.025
    errors[: int(r * errors.size)] = 3.0  # 2.5 % failures
    m = FailurePrediction().metrics(errors, Gaussian(np.full(errors.size, 0.05)))
    assert m["predicted_failure_rate"] == 0.0
    assert m["recall"] == pytest.approx(0.5)
    assert m["precision"] == pytest.approx((2 - r) / 2)  # 0.9875, the paper's MCDropout-Uncalib
    assert 0.49 < m["f1"] < 0.5


def test_nll_is_the_mean_negative_log_density() -> None:
    e = np.array([0.0, 0.5, -1.0])
    m = FailurePrediction().metrics(e, Gaussian(np.array([1.0, 1.0, 1.0])))
    assert m["nll"] == pytest.approx(np.mean(0.5 * np.log(2 * np.pi) + 0.5 * e ** 2))


@pytest.mark.parametrize("with_var", [False, True])
def test_nll_calibration_recovers_a_known_sigma(with_var: bool) -> None:
    rng = np.random.default_rng(2)
    n, true_sigma = 200_000, 0.37
    var = rng.uniform(0, 0.5, n) ** 2 if with_var else np.zeros(n)
    e = rng.normal(0, np.sqrt(true_sigma ** 2 + var))
    assert fit_sigma_h(e, var) == pytest.approx(true_sigma, rel=0.01)


def _naive_sga(cost: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    b, c, d, h, wd = cost.shape
    out = torch.zeros_like(cost)
    for bi in range(b):
        for ci in range(c):
            for y in range(h):
                for x in range(wd):
                    for k in range(d):
                        prev = out[bi, ci, :, y, x - 1] if x > 0 else torch.zeros(d)
                        wt = w[bi, :, y, x]
                        out[bi, ci, k, y, x] = (
                            wt[0] * cost[bi, ci, k, y, x] + wt[1] * prev[k]
                            + wt[2] * (prev[k - 1] if k > 0 else 0.0)
                            + wt[3] * (prev[k + 1] if k < d - 1 else 0.0)
                            + wt[4] * prev.max())
    return out


def test_sga_matches_a_naive_loop() -> None:
    g = torch.Generator().manual_seed(0)
    cost = torch.randn(1, 2, 4, 3, 5, generator=g)
    weights = normalise_sga_weights(torch.randn(1, 20, 3, 5, generator=g))
    torch.testing.assert_close(_sga_scan(cost, weights[:, 0]), _naive_sga(cost, weights[:, 0]))
    # the 4 directions are the same scan on flipped / transposed volumes, max-combined
    rl = _naive_sga(cost.flip(-1), weights[:, 1].flip(-1)).flip(-1)
    tb = _naive_sga(cost.transpose(-1, -2), weights[:, 2].transpose(-1, -2)).transpose(-1, -2)
    bt = _naive_sga(cost.transpose(-1, -2).flip(-1),
                    weights[:, 3].transpose(-1, -2).flip(-1)).flip(-1).transpose(-1, -2)
    lr = _naive_sga(cost, weights[:, 0])
    expect = torch.maximum(torch.maximum(lr, rl), torch.maximum(tb, bt))
    torch.testing.assert_close(sga(cost, weights), expect)
    assert torch.allclose(weights.abs().sum(dim=2), torch.ones(1, 4, 3, 5), atol=1e-5)


def test_lga_matches_a_naive_sum() -> None:
    g = torch.Generator().manual_seed(1)
    cost = torch.randn(1, 4, 5, 6, generator=g)
    raw = torch.randn(1, 27, 5, 6, generator=g)
    out = lga(cost, raw, kernel=3)
    w = raw / (raw.abs().sum(1, keepdim=True) + 1e-6)
    y, x, d = 2, 3, 1
    acc, i = 0.0, 0
    for dd in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                dk, yy, xx = d + dd, y + dy, x + dx
                inside = 0 <= dk < 4 and 0 <= yy < 5 and 0 <= xx < 6
                acc += float(w[0, i, y, x]) * (float(cost[0, dk, yy, xx]) if inside else 0.0)
                i += 1
    assert float(out[0, d, y, x]) == pytest.approx(acc, abs=1e-5)


def test_lga_gradient_matches_autograd_of_the_plain_sum() -> None:
    """The hand-written backward against torch's numerical and autograd gradients."""
    from ipr_exp.perception.guided_aggregation import _lga_shifts, _LGASum

    g = torch.Generator().manual_seed(2)
    cost = torch.randn(2, 3, 4, 5, generator=g, dtype=torch.float64, requires_grad=True)
    wts = torch.randn(2, 27, 4, 5, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda c, w: _LGASum.apply(c, w, 3), (cost, wts))

    def plain(c: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        padded = torch.nn.functional.pad(c, (1, 1, 1, 1, 1, 1))
        return sum(w[:, i:i + 1] * padded[:, dd:dd + 3, dy:dy + 4, dx:dx + 5]
                   for i, (dd, dy, dx) in enumerate(_lga_shifts(3)))

    up = torch.randn(2, 3, 4, 5, generator=g, dtype=torch.float64)
    ours = torch.autograd.grad((_LGASum.apply(cost, wts, 3) * up).sum(), (cost, wts))
    ref = torch.autograd.grad((plain(cost, wts) * up).sum(), (cost, wts))
    for a, b in zip(ours, ref, strict=True):
        torch.testing.assert_close(a, b)


def _pair(h: int = 16, w: int = 24) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    left = torch.rand(1, 3, h, w, generator=g) - 0.5
    return left, torch.roll(left, -2, dims=-1)


def test_net_output_shape_and_range() -> None:
    torch.manual_seed(0)
    net = GANetLike(**TINY).eval()
    left, right = _pair(18, 26)  # not multiples of 4: padded and cropped back
    d = net(left, right)
    assert d.shape == (1, 18, 26)
    assert float(d.min()) >= 0 and float(d.max()) <= TINY["max_disp"] - 1


@pytest.mark.parametrize("parallel", [True, False])
def test_mc_dropout_samples_differ(parallel: bool) -> None:
    torch.manual_seed(0)
    net = GANetLike(**TINY)
    left, right = _pair()
    mc = MCDropout(net, samples=3, parallel=parallel)
    s = mc.disparity_samples(left, right)
    assert s.shape == (3, 1, 16, 24)
    assert not torch.allclose(s[0], s[1]) and not torch.allclose(s[1], s[2])
    assert not net.training  # the wrapped model is left in eval mode
    mu, var = mc.moments(left, right, fx_baseline=10.0)
    assert float(var.mean()) > 0
    with pytest.raises(ValueError, match="dropout rate > 0"):
        MCDropout(GANetLike(**{**TINY, "dropout": 0.0}))


def test_parallel_mc_dropout_keeps_frames_apart_and_is_seeded() -> None:
    """A batch of 2 frames x 3 samples: each sample of frame k is a pass over frame k."""
    torch.manual_seed(0)
    net = GANetLike(**TINY)
    l0, r0 = _pair()
    l1, r1 = torch.flip(l0, dims=[-1]), torch.flip(r0, dims=[-1])
    left, right = torch.cat([l0, l1]), torch.cat([r0, r1])
    mc = MCDropout(net, samples=3, parallel=True, seed=5)
    s = mc.disparity_samples(left, right)
    assert s.shape == (3, 2, 16, 24)
    net.eval()
    with torch.no_grad():
        plain = net(left, right)  # dropout off
    # the samples scatter around their own frame's dropout-free output, not the other's
    for k in (0, 1):
        own = (s[:, k] - plain[k]).abs().mean()
        other = (s[:, k] - plain[1 - k]).abs().mean()
        assert own < other
    torch.testing.assert_close(mc.disparity_samples(left, right), s)  # seeded: repeatable


@pytest.mark.parametrize("parallel", [True, False])
def test_ensemble_members_are_independent_and_deterministic(parallel: bool) -> None:
    nets = []
    for seed in (0, 1000, 2000):
        torch.manual_seed(seed)
        nets.append(GANetLike(**TINY))
    p0, p1 = (torch.cat([p.flatten() for p in n.parameters()]) for n in nets[:2])
    assert not torch.allclose(p0, p1)  # different initialisation, no shared weights
    assert all(a is not b for a, b in zip(nets[0].parameters(), nets[1].parameters(),
                                          strict=True))
    ens = Ensemble(nets, members=3, parallel=parallel)
    left, right = _pair()
    s1, s2 = ens.disparity_samples(left, right), ens.disparity_samples(left, right)
    torch.testing.assert_close(s1, s2)  # dropout off: repeatable
    assert not torch.allclose(s1[0], s1[1])
    with torch.no_grad():
        for k, net in enumerate(nets):  # each member is its own net's plain pass
            torch.testing.assert_close(s1[k], net.eval()(left, right), atol=1e-5, rtol=1e-4)
        nets[1].feat_half[0].weight.add_(1.0)  # changing one member leaves the others alone
    ens.attach(nets)  # parallel members are a snapshot of the weights: re-attach
    s3 = ens.disparity_samples(left, right)
    torch.testing.assert_close(s3[0], s1[0], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(s3[2], s1[2], atol=1e-5, rtol=1e-4)
    assert not torch.allclose(s3[1], s1[1])
    with pytest.raises(ValueError, match="distinct"):
        Ensemble([nets[0], nets[0], nets[1]], members=3)


def test_parallel_ensemble_needs_one_architecture() -> None:
    nets = [GANetLike(**TINY), GANetLike(**{**TINY, "channels": 6})]
    with pytest.raises(ValueError, match="one architecture"):
        Ensemble(nets, members=2, parallel=True)
    Ensemble(nets, members=2, parallel=False)  # one after another is fine


def test_parallel_sampling_memory_grows_with_the_samples() -> None:
    """The paper's point, on tensors: batched samples cost S times one pass."""
    from ipr_exp.evaluation.compute_cost import tensor_peak_mb

    torch.manual_seed(0)
    net = GANetLike(**{**TINY, "max_disp": 16})
    left, right = _pair(64, 96)
    peaks = {}
    for parallel in (True, False):
        for samples in (2, 4):
            mc = MCDropout(net, samples=samples, parallel=parallel)
            peaks[parallel, samples] = tensor_peak_mb(lambda m=mc: m.moments(left, right, 1.0))
    assert 1.6 < peaks[True, 4] / peaks[True, 2] < 2.4
    assert peaks[False, 4] / peaks[False, 2] < 1.3
    assert peaks[True, 4] > 2.5 * peaks[False, 4]


def test_tensor_peak_counts_live_tensors() -> None:
    from ipr_exp.evaluation.compute_cost import tensor_peak_mb

    def two_live() -> None:
        a = torch.ones(1_000_000)  # 4 MB
        b = a * 2  # 8 MB live
        del a
        c = b + 1  # still 8 MB live
        del b, c

    assert tensor_peak_mb(two_live) == pytest.approx(8e6 / 2 ** 20, rel=0.02)




def test_ipr_ensemble_averages_variances() -> None:
    s = torch.tensor([[1.0], [2.0], [2.0]])
    torch.testing.assert_close(ensemble_gaussian(s), torch.tensor([3.0]).sqrt())


def test_nan_disparity_is_a_clear_error() -> None:
    d = torch.tensor([[[4.0, float("nan")], [2.0, 1.0]]])
    with pytest.raises(StereoInputError, match="1 NaN/inf pixels"):
        disparity_to_depth(d, 10.0)


def test_nan_images_are_a_clear_error() -> None:
    left, right = _pair()
    left[0, 0, 0, 0] = float("nan")
    with pytest.raises(StereoInputError, match="NaN"):
        GANetLike(**TINY)(left, right)


def test_image_pair_of_different_sizes_is_a_clear_error() -> None:
    net = StereoNetDepth(GANetLike(**TINY))
    from ipr_exp.data.calib import StereoCalib

    calib = StereoCalib(K=np.eye(3) * [[20], [20], [1]], baseline_m=0.5)
    left = np.zeros((16, 24, 3), np.uint8)
    with pytest.raises(StereoInputError, match="sizes differ"):
        net.depth(left, np.zeros((16, 20, 3), np.uint8), calib)
    with pytest.raises(StereoInputError, match="sizes differ"):
        GANetLike(**TINY)(*(_pair(16, 24)[0], _pair(16, 20)[0]))


def _save_ckpt(module: torch.nn.Module, path: Path) -> Path:
    torch.save({"state_dict": module.state_dict(),
                "hyper_parameters": dict(module.hparams)}, path)
    return path


def test_checkpoint_from_another_architecture_is_a_clear_error(tmp_path: Path) -> None:
    pix = _save_ckpt(PixelNetModule({"channels": 4, "max_disp": 8}), tmp_path / "pix.ckpt")
    with pytest.raises(CheckpointMismatchError, match="holds a PixelIntrospectionNet"):
        load_net_checkpoint(pix, GANetLike)
    small = _save_ckpt(StereoNetModule(TINY), tmp_path / "small.ckpt")
    with pytest.raises(CheckpointMismatchError, match="channels: checkpoint 4 vs config 8"):
        load_net_checkpoint(small, GANetLike, {**TINY, "channels": 8})
    net = load_net_checkpoint(small, GANetLike, TINY)  # the matching config loads
    assert isinstance(net, GANetLike)
    # weights that do not fit the declared architecture
    state = torch.load(small, weights_only=False)
    state["hyper_parameters"]["net_kwargs"] = {**TINY, "channels": 6}
    torch.save(state, tmp_path / "bad.ckpt")
    with pytest.raises(CheckpointMismatchError, match="weights do not fit"):
        load_net_checkpoint(tmp_path / "bad.ckpt", GANetLike)


@pytest.mark.parametrize("parallel", [True, False])
def test_the_ensembles_extra_on_fs_disparity_is_the_whole_ensemble(parallel: bool) -> None:
    """The compute-cost extra of a sampling baseline (members 1..N-1 combined with F's
    disparity, given) is the same estimate as the N members run together."""
    nets = []
    for seed in (0, 1000, 2000):
        torch.manual_seed(seed)
        nets.append(GANetLike(**TINY).eval())
    left, right = _pair()
    whole = Ensemble(nets, members=3, parallel=parallel).moments(left, right, 20.0)
    with torch.no_grad():
        f_disp = nets[0](left, right)
    rest = Ensemble(nets[1:], members=2, parallel=parallel)
    extra = rest.moments_with(f_disp, left, right, 20.0)
    for a, b in zip(whole, extra, strict=True):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)
    one = Ensemble(nets[2:], members=1, parallel=parallel)  # N = 2: one more member
    assert one.disparity_samples(left, right).shape[0] == 1


@pytest.mark.parametrize("size", [(240, 320), (100, 200), (37, 61)])
def test_i_fs_banded_inference_head_is_the_whole_image_head_in_less_memory(
        size: tuple[int, int]) -> None:
    """At inference I_F's head runs in bands of rows (one full-resolution map alive, not
    three): the head the net is trained with to float rounding (bit-identical at the
    profiles' sizes), and lighter; sizes the context's stride does not divide take the
    whole-image head."""
    from ipr_exp.evaluation.compute_cost import tensor_peak_mb
    from ipr_exp.introspection.pixel_net import PixelIntrospectionNet

    torch.manual_seed(0)
    net = PixelIntrospectionNet(channels=8).eval()
    h, w = size
    left, disp = torch.rand(1, 3, h, w), torch.rand(1, h, w) * 40 + 1
    depth = 50.0 / disp
    trained_path = net(left, disp, depth).detach()  # grad on: the whole-image head
    with torch.no_grad():
        torch.testing.assert_close(net(left, disp, depth), trained_path, rtol=1e-6, atol=0)
        banded = tensor_peak_mb(lambda: net(left, disp, depth))
    whole = tensor_peak_mb(lambda: net(left, disp, depth).detach())
    if h % 4 == 0 and w % 4 == 0:
        assert banded < 0.7 * whole, (banded, whole)
