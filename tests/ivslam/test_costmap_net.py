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
