"""Committed stereo weights: exported with provenance, used only when they are what the run
would train, refused when a file was changed."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from ipr_exp.contracts.checkpoints import CheckpointMismatchError
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_weights import (
    export_members,
    load_members,
    read_provenance,
    why_not_usable,
)
from ipr_exp.perception.trained_stereo import TrainedStereoNet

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


def test_learning_curve_of_committed_weights_names_their_own_validation_sessions(
        tmp_path, monkeypatch) -> None:
    """Issue 30, item 5: the figure of a committed net's curves names the sessions those
    curves were measured on (its provenance's), not the run's validation frames."""
    import json
    from pathlib import Path
    from types import SimpleNamespace

    from ipr_exp.training import stereo_members as sm

    folder = Path(sm._CHECKOUT) / "weights" / "stereo_net" / "default"
    prov = json.loads((folder / "provenance.json").read_text())
    ctx = SimpleNamespace(cfg=SimpleNamespace(paths=SimpleNamespace(root=str(tmp_path))),
                          tracker=SimpleNamespace(set_tag=lambda *a: None,
                                                  log_artifact=lambda *a: None),
                          results_dir=tmp_path, part_work_dir=lambda: tmp_path / "work")
    got = sm._committed_members(ctx, str(folder), prov["net_kwargs"], None,
                                prov["data_hash"], [int(m["seed"]) for m in prov["members"]])
    assert got is not None
    _, curves, _, sessions = got
    assert sessions == prov["val_sessions"]
    titles: list[list[str]] = []
    monkeypatch.setattr(sm, "learning_curve_figure", lambda c, p, s: titles.append(s))
    sm._learning_curve(ctx, curves, sessions)
    sm._learning_curve(ctx, curves, None)  # no validation frames: no figure
    assert titles == [prov["val_sessions"]]
    assert sm._sessions({"name": ["city/s004/000001", "city/s005/000002"]}) == [
        "city/s004", "city/s005"]


def test_the_accuracy_table_says_whether_f_was_committed_or_trained(tmp_path) -> None:
    import json

    from ipr_exp.experiments.stereo_uncertainty import _members_source

    assert _members_source(tmp_path) == "unknown"
    (tmp_path / "perceive").mkdir()
    path = tmp_path / "perceive" / "stereo_members.json"
    path.write_text(json.dumps([f"weights/stereo_net/default/member{m}.pt" for m in range(3)]))
    assert _members_source(tmp_path) == "committed (weights/stereo_net/default)"
    path.write_text(json.dumps([f"x/stereo_uncertainty/stereo_net/member{m}/last.ckpt"
                                for m in range(3)]))
    assert _members_source(tmp_path) == "trained in this run"


def test_each_replicate_seed_reads_its_own_committed_members() -> None:
    """Issue 30, item 2: seed 0 keeps weights/stereo_net/default, seed k its own folder
    (``make stereo-weights SEED=k``), never seed 0's (whose members' seeds would not match
    anyway, so the run would silently train from scratch)."""
    from helpers import compose_cfg

    got = {s: compose_cfg(["experiment=stereo_uncertainty", "profile=default", f"seed={s}"]
                          ).stereo_uncertainty.weights.init for s in (0, 1, 2)}
    assert got == {0: "weights/stereo_net/default", 1: "weights/stereo_net/default-seed1",
                   2: "weights/stereo_net/default-seed2"}
