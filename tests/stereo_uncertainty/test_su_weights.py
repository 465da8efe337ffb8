"""Committed stereo weights: exported with provenance, used only when they are what the run
would train, refused when a file was changed."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_weights import (
    export_members,
    load_members,
    read_provenance,
    why_not_usable,
)
from ipr_exp.perception.trained_stereo import TrainedStereoNet
from ipr_exp.training.checkpoints import CheckpointMismatchError

TINY = dict(max_disp=8, channels=4, cost_channels=2, dropout=0.1, downsample=4)


def _export(folder: Path) -> list[GANetLike]:
    nets = []
    for seed in (0, 1000):
        torch.manual_seed(seed)
        nets.append(GANetLike(**TINY).eval())
    export_members(folder, nets, [0, 1000], [[{"epoch": 0.0, "val_epe_px": 1.0}], []],
                   {"net_kwargs": TINY, "data_hash": "abc", "seed": 0})
    return nets


def test_exported_members_load_back_identical(tmp_path: Path) -> None:
    nets = _export(tmp_path / "w")
    prov = read_provenance(tmp_path / "w")
    assert why_not_usable(prov, TINY, "abc", [0, 1000]) is None
    loaded = load_members(tmp_path / "w", prov)
    x = torch.rand(1, 3, 16, 24) - 0.5
    with torch.no_grad():
        for a, b in zip(nets, loaded, strict=True):
            torch.testing.assert_close(a(x, x), b(x, x), rtol=0, atol=0)
    # a member file is also a perception function for experiment=stereo_accuracy
    net = TrainedStereoNet(str(tmp_path / "w" / "member0.pt"))
    assert net.range_for(None, 24) == TINY["max_disp"]  # type: ignore[arg-type]


def test_weights_of_other_data_config_or_seeds_are_not_used(tmp_path: Path) -> None:
    _export(tmp_path / "w")
    prov = read_provenance(tmp_path / "w")
    assert "other data" in why_not_usable(prov, TINY, "xyz", [0, 1000])
    assert "architecture" in why_not_usable(prov, {**TINY, "channels": 8}, "abc", [0, 1000])
    assert "seeds" in why_not_usable(prov, TINY, "abc", [1, 1001])


def test_a_changed_weight_file_is_an_error(tmp_path: Path) -> None:
    _export(tmp_path / "w")
    path = tmp_path / "w" / "member1.pt"
    blob = torch.load(path, weights_only=True)
    next(iter(blob["state_dict"].values())).add_(1.0)
    torch.save(blob, path)
    with pytest.raises(CheckpointMismatchError, match="member1.pt does not match its SHA-256"):
        load_members(tmp_path / "w", read_provenance(tmp_path / "w"))
    with pytest.raises(FileNotFoundError, match="make stereo-weights"):
        read_provenance(tmp_path / "nowhere")
