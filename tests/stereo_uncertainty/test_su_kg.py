"""KG (a stereo net with a predicted-variance head, trained by NLL) learns where it is
wrong: on tiny synthetic pairs whose lower half is a texture-less surface at an unknown
disparity, a short fine-tune through the real method, module and trainer makes the
predicted sigma there several times that of the textured upper half. A head that gets no
gradient, a loss that ignores sigma or a method that never trains fails here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from scipy.ndimage import gaussian_filter

from ipr_exp.baselines.kg_variance import KGVariance, VarianceHeadStereoNet
from ipr_exp.contracts.checkpoints import load_net_checkpoint
from ipr_exp.methods.base import MethodStage
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_tensors import images_to_tensor
from ipr_exp.pipeline import StageContext

NET = dict(max_disp=16, channels=8, cost_channels=4, dropout=0.0, downsample=4,
           half_stage=True, refine_channels=8)


def _pairs(n: int, seed: int, h: int = 16, w: int = 48) -> dict[str, np.ndarray]:
    """Upper half: a texture at 6 px disparity (the right image is the left one shifted);
    lower half: a texture-less surface at a random disparity in [2, 12] px per pair, which
    no net can recover: its errors are large, and the image shows where."""
    rng = np.random.default_rng(seed)
    left, right, depth = [], [], []
    for _ in range(n):
        tex = gaussian_filter(rng.uniform(0, 255, (h, w + 8, 3)), (0.7, 0.7, 0))
        img_l, img_r = tex[:, 6:w + 6].copy(), tex[:, :w].copy()
        img_l[h // 2:] = img_r[h // 2:] = 128.0
        disp = np.full((h, w), 6.0, np.float32)
        disp[h // 2:] = rng.uniform(2, 12)
        left.append(img_l.clip(0, 255).astype(np.uint8))
        right.append(img_r.clip(0, 255).astype(np.uint8))
        depth.append(60.0 / disp)  # f*b = 60 px m
    return {"left": np.stack(left), "right": np.stack(right), "depth": np.stack(depth),
            "fxb": np.full(n, 60.0)}


def _stage(tmp_path: Path) -> MethodStage:
    cfg = OmegaConf.create({
        "seed": 0, "trainer": {"_target_": "ipr_exp.training.trainer.TrainerSettings",
                               "num_threads": 1},
        "stereo_uncertainty": {"schedule": {"stereo_crop": [16, 48]},
                               "evaluation": {"max_depth_m": 50.0, "threshold_m": 1.0}}})
    ctx = StageContext(cfg, None, tmp_path, tmp_path, tmp_path, "stereo_uncertainty")
    return MethodStage(ctx, cfg.stereo_uncertainty)  # type: ignore[arg-type]


def _log_sigma(net: VarianceHeadStereoNet, data: dict) -> np.ndarray:
    with torch.no_grad():
        _, s = net.eval()(images_to_tensor(data["left"]), images_to_tensor(data["right"]))
    return s.numpy()[:, :, 8:]  # columns whose match lies inside the right image


def test_kg_learns_a_larger_sigma_where_matching_is_impossible(tmp_path: Path,
                                                               monkeypatch) -> None:
    monkeypatch.setattr("ipr_exp.tracking.lightning_logger", lambda tracker: False)
    torch.manual_seed(0)
    f = GANetLike(**NET)
    train, held_out = _pairs(128, seed=1), _pairs(8, seed=2)
    kg = KGVariance(epochs=1, steps_per_epoch=300, batch_size=4, lr=4e-3, head_channels=8)
    untrained = VarianceHeadStereoNet(NET, "ipr_exp.perception.stereo_net.GANetLike")
    before = _log_sigma(untrained, held_out)
    kg.prepare(_stage(tmp_path), [f], train, "tiny")
    after = _log_sigma(kg.net, held_out)
    h = after.shape[1] // 2
    gap_before = before[:, h:].mean() - before[:, :h].mean()
    gap_after = after[:, h + 1:].mean() - after[:, :h - 1].mean()
    assert abs(gap_before) < 0.2, gap_before
    assert gap_after > np.log(2.0), (gap_before, gap_after)  # sigma over 2x larger
    # the exported checkpoint is the class the config named, with its head
    net = load_net_checkpoint(tmp_path / "stereo_uncertainty" / "kg" / "last.ckpt")
    assert isinstance(net, VarianceHeadStereoNet) and isinstance(net.base, GANetLike)
    # the method's perceive gives depth and sigma maps and KG's own accuracy
    got = kg.perceive(held_out, "id_test")
    assert got.arrays["kg_sigma"].shape == held_out["depth"].shape
    assert (got.arrays["kg_sigma"] > 0).all() and "KG" in got.accuracy


def test_kgs_extra_cost_is_its_head_alone_and_the_head_is_the_nets_own(tmp_path: Path) -> None:
    """compute cost times KG's ``uncertainty`` part as the head and sigma propagation on
    F's disparity (like IPr's I_F), never as a clipped difference of two noisy medians;
    the head it runs is the one the full pass runs."""
    torch.manual_seed(0)
    net = VarianceHeadStereoNet(NET, "ipr_exp.perception.stereo_net.GANetLike").eval()
    data = _pairs(2, seed=3)
    left, right = images_to_tensor(data["left"]), images_to_tensor(data["right"])
    with torch.no_grad():
        outs, log_sigma = net(left, right, all_outputs=True)
        assert torch.equal(net.log_sigma(left, outs), log_sigma)
    path = tmp_path / "kg.ckpt"
    torch.save({"hyper_parameters": {
        "architecture": "ipr_exp.baselines.kg_variance.VarianceHeadStereoNet",
        "net_kwargs": net.hparams_dict},
        "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}}, path)
    recipe = {"kg": str(path), "min_sigma_m": 0.05}
    disp = torch.full(left.shape[:1] + left.shape[-2:], 8.0)
    inputs = {"left": left, "right": right, "disp": disp, "depth": 60.0 / disp,
              "fx_baseline": 60.0}
    head = KGVariance.cost_runner(recipe, "uncertainty", inputs, "cpu")
    total = KGVariance.cost_runner(recipe, "total", inputs, "cpu")
    assert head is not None and total is not None
    assert KGVariance.cost_runner(recipe, "perception", inputs, "cpu") is None
    with torch.no_grad():
        depth, sigma = head()
        assert torch.allclose(depth, torch.full_like(depth, 7.5))
        assert (sigma > 0.05).all() and sigma.shape == disp.shape
        assert len(total()) == 3  # disparity, depth, sigma of the full pass
