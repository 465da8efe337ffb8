"""The cost-map net: output stride 8, masked MSE, deterministic training, export."""

from __future__ import annotations

from pathlib import Path

import cv2
import lightning as L
import numpy as np
import pytest
import torch

from ipr_exp.introspection.costmap_net import (
    CostmapDataset,
    CostmapModule,
    CostmapNet,
    CostmapNetSettings,
    CostmapPredictor,
    export,
    masked_mse,
)


def test_encoder_is_dilated_to_output_stride_8() -> None:
    net = CostmapNet(width_mult=0.35, decoder_channels=8).eval()
    with torch.no_grad():
        f160 = net.stem(torch.zeros(1, 3, 64, 96))
        f320 = net.last(f160)
        main, aux = net(torch.zeros(1, 3, 64, 96))
    assert f160.shape[-2:] == (8, 12) and f320.shape[-2:] == (8, 12)
    assert main.shape == aux.shape == (1, 64, 96)


def test_masked_mse_ignores_unmasked_pixels() -> None:
    pred = torch.tensor([[0.0, 1.0], [5.0, 5.0]])
    target = torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    mask = torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    assert masked_mse(pred, target, mask).item() == 0.5


def _items(tmp: Path, n: int = 4) -> list[tuple[Path, Path, Path]]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
        cost = np.zeros((48, 64), np.uint8)
        cost[:, :32] = 255
        mask = np.full((48, 64), 255, np.uint8)
        paths = [tmp / f"{k}{i}.png" for k in ("img", "cost", "mask")]
        for p, a in zip(paths, (img, cost, mask), strict=True):
            cv2.imwrite(str(p), a)
        out.append(tuple(paths))
    return out


def _train(items: list, tmp: Path) -> CostmapModule:
    s = CostmapNetSettings(width_mult=0.35, decoder_channels=8, epochs=2, batch_size=2,
                           input_width=64)
    L.seed_everything(0, workers=True)
    m = CostmapModule(s)
    loader = torch.utils.data.DataLoader(CostmapDataset(items, 64), batch_size=2, shuffle=True,
                                         generator=torch.Generator().manual_seed(0))
    L.Trainer(max_epochs=2, accelerator="cpu", logger=False, deterministic=True,
              enable_progress_bar=False, enable_model_summary=False,
              enable_checkpointing=False, default_root_dir=str(tmp)).fit(m, loader)
    return m


def test_training_is_deterministic_and_export_predicts(tmp_path: Path) -> None:
    items = _items(tmp_path)
    a, b = _train(items, tmp_path), _train(items, tmp_path)
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    path = export(a, tmp_path / "model" / "costmap_net.pt")
    pred = CostmapPredictor(path)
    c = pred(np.zeros((48, 64, 3), np.uint8))
    assert c.shape == (48, 64) and c.dtype == np.float32
    assert 0.0 <= c.min() and c.max() <= 1.0 and pred.calls == 1


class _Ramp(torch.nn.Module):
    """A stand-in net whose prediction is the pixel's column / width (known quantiles)."""

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        w = x.shape[-1]
        ramp = (torch.arange(w, dtype=torch.float32) / w).expand(x.shape[0], x.shape[-2], w)
        return ramp, ramp


def test_calibrated_export_maps_training_quantiles_to_0_1_and_0_9(tmp_path: Path) -> None:
    """The export's sigmoid is fitted to the net's own training predictions: their median
    becomes cost 0.5 and their 10 / 90 % quantiles 0.1 / 0.9, whatever their scale (the
    original's fixed sigmoid(20 (p - 0.5)) gives predictions near the label mean ~0.1 a
    cost near 0)."""
    from ipr_exp.introspection.costmap_net import calibrate_export

    m = CostmapModule(CostmapNetSettings(width_mult=0.35, decoder_channels=8, input_width=64))
    m.net = _Ramp()
    slope, center = calibrate_export(m, _items(tmp_path, 2), 0.1, 0.9)
    p = np.tile(np.arange(64) / 64, 2 * 48)  # every masked pixel of the two items
    q10, q50, q90 = np.quantile(p, [0.1, 0.5, 0.9])
    cost = 1 / (1 + np.exp(-slope * (np.array([q10, q50, q90]) - center)))
    assert cost == pytest.approx([0.1, 0.5, 0.9], abs=1e-6)
    m.net = _Const()
    assert calibrate_export(m, _items(tmp_path, 2), 0.1, 0.9) == (20.0, 0.5)  # no spread


class _Const(_Ramp):
    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.full(x.shape[:1] + x.shape[-2:], 0.2)
        return z, z


def _write(tmp: Path, stem: str, arrays: dict[str, np.ndarray]) -> tuple[Path, ...]:
    """Each array as ``<key><stem>.png``; the paths in the dict's order (a training item)."""
    paths = []
    for key, a in arrays.items():
        paths.append(tmp / f"{key}{stem}.png")
        cv2.imwrite(str(paths[-1]), a)
    return tuple(paths)


def _stereo_items(tmp: Path, n: int, seed: int) -> list[tuple[Path, ...]]:
    """Left and right noise images that agree on one half and not on the other (which half
    at random): the cost is 1 where they disagree. The left image alone cannot tell which."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        left = rng.integers(0, 255, (32, 64, 3), dtype=np.uint8)
        right, cost = left.copy(), np.zeros((32, 64), np.uint8)
        half = slice(0, 32) if rng.random() < 0.5 else slice(32, 64)
        right[:, half] = rng.integers(0, 255, (32, 32, 3), dtype=np.uint8)
        cost[:, half] = 255
        mask = np.full((32, 64), 255, np.uint8)
        out.append(_write(tmp, f"{seed}_{i}", {"img": left, "cost": cost, "mask": mask,
                                                "right": right}))
    return out


def _fit_small(data: CostmapDataset, epochs: int, tmp: Path, **kw: str) -> CostmapModule:
    """A small net fitted on ``data`` (seeded, deterministic), returned in eval mode."""
    s = CostmapNetSettings(width_mult=0.35, decoder_channels=8, batch_size=4,
                           input_width=64, lr=0.05, **kw)
    L.seed_everything(0, workers=True)
    m = CostmapModule(s)
    loader = torch.utils.data.DataLoader(data, batch_size=4, shuffle=True,
                                         generator=torch.Generator().manual_seed(0))
    L.Trainer(max_epochs=epochs, accelerator="cpu", logger=False, deterministic=True,
              enable_progress_bar=False, enable_model_summary=False,
              enable_checkpointing=False, default_root_dir=str(tmp)).fit(m, loader)
    m.net.eval()
    return m


def _held_out_mse(fit: list, held_out: list, views: str, tmp: Path) -> float:
    def data(items: list) -> CostmapDataset:
        return CostmapDataset(items if views == "stereo" else [i[:3] for i in items], 64)

    m = _fit_small(data(fit), 12, tmp, views=views)
    with torch.no_grad():
        errs = [masked_mse(m.net(x[None])[0][0], t, k).item() for x, t, k in data(held_out)]
    return float(np.mean(errs))


def test_a_stereo_net_learns_what_the_left_image_cannot_show(tmp_path: Path) -> None:
    """Where left and right disagree is invisible in the left image: on held-out pairs the
    left-only net stays near the 0.25 of predicting 0.5 everywhere, the stereo net learns
    it."""
    fit, held_out = _stereo_items(tmp_path, 32, 1), _stereo_items(tmp_path, 16, 2)
    x, _, _ = CostmapDataset(fit, 64)[0]
    assert x.shape == (6, 32, 64)
    left_only = _held_out_mse(fit, held_out, "left", tmp_path)
    stereo = _held_out_mse(fit, held_out, "stereo", tmp_path)
    assert left_only > 0.2
    assert stereo < 0.5 * left_only


def test_a_stereo_predictor_needs_the_right_image_and_the_tracker_passes_it(
        tmp_path: Path) -> None:
    s = CostmapNetSettings(width_mult=0.35, decoder_channels=8, input_width=64,
                           views="stereo")
    m = CostmapModule(s)
    assert m.net.stem[0][0].in_channels == 6
    pred = CostmapPredictor(export(m, tmp_path / "model" / "costmap_net.pt"))
    img = np.zeros((48, 64, 3), np.uint8)
    with pytest.raises(ValueError, match="right image"):
        pred(img)
    assert pred(img, img).shape == (48, 64)
    with pytest.raises(ValueError, match="views"):
        CostmapNetSettings(views="both")
    # the tracker hands a stereo predictor both images of every frame
    from helpers import run_slam

    from ipr_exp.data.sim_format import load_sequence
    from ipr_exp.data.street_scene import write_street_session

    seq = load_sequence(write_street_session(tmp_path / "s000", 3, 320, 240, seed=3))
    seen: list[bool] = []

    class _Spy:
        views = "stereo"

        def __call__(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
            seen.append(np.array_equal(right, seq[len(seen)].right))
            return pred(left, right)

    run_slam(seq, cost_fn=_Spy())
    assert seen == [True, True, True]


def _dot_items(tmp: Path, n: int, seed: int) -> list[tuple[Path, ...]]:
    """Gray images with a few bright 2x2 dots: the cost is 1 on each dot and 0 on the rest,
    so the label changes within one stride-8 cell."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        img = np.full((32, 64, 3), 60, np.uint8)
        cost = np.zeros((32, 64), np.uint8)
        for _ in range(6):
            r, c = rng.integers(2, 30), rng.integers(2, 62)
            img[r:r + 2, c:c + 2] = 250
            cost[r:r + 2, c:c + 2] = 255
        mask = np.full((32, 64), 255, np.uint8)
        out.append(_write(tmp, f"dot{seed}_{i}", {"img": img, "cost": cost, "mask": mask}))
    return out


def _dot_auroc(fit: list, held_out: list, decoder: str, tmp: Path) -> float:
    from sklearn.metrics import roc_auc_score

    m = _fit_small(CostmapDataset(fit, 64), 10, tmp, decoder=decoder)
    data = CostmapDataset(held_out, 64)
    with torch.no_grad():
        pred = np.concatenate([m.net(x[None])[0][0].numpy().ravel() for x, _, _ in data])
    truth = np.concatenate([t.numpy().ravel() > 0.5 for _, t, _ in data])
    return float(roc_auc_score(truth, pred))


def test_the_skip_decoder_separates_what_one_stride_8_cell_blends(tmp_path: Path) -> None:
    """2x2 dots with cost 1 among cost-0 pixels: the C1 head's stride-8 map blurs each dot
    over its cell and ranks the dot's pixels above their neighbours barely better than
    chance; the skip decoder reads the stride-2 feature and ranks them nearly perfectly on
    held-out images.
    An old export (no ``decoder`` in its settings) still loads as C1."""
    fit, held_out = _dot_items(tmp_path, 24, 1), _dot_items(tmp_path, 8, 2)
    c1 = _dot_auroc(fit, held_out, "c1", tmp_path)
    skip = _dot_auroc(fit, held_out, "skip", tmp_path)
    assert skip > 0.97
    assert skip - c1 > 0.2  # measured: C1 0.58, skip 0.99
    with pytest.raises(ValueError, match="decoder"):
        CostmapNetSettings(decoder="unet")
    m = CostmapModule(CostmapNetSettings(width_mult=0.35, decoder_channels=8, input_width=64))
    path = export(m, tmp_path / "old" / "costmap_net.pt")
    import json

    meta = json.loads(path.with_suffix(".json").read_text())
    del meta["decoder"]
    path.with_suffix(".json").write_text(json.dumps(meta))
    assert CostmapPredictor(path).model.net.decoder == "c1"
