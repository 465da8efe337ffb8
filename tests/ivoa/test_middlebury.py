"""Middlebury loading from a folder the test writes, its errors, and stereo_accuracy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import compose_cfg, run_cli
from ivoa_synth import Box, Scene, stereo

from ipr_exp.data import DataError, write_rgb_png
from ipr_exp.data.middlebury import MiddleburyPair, read_pfm, write_pfm
from ipr_exp.data.splits import resolve_split
from ipr_exp.evaluation.perception_accuracy import disparity_metrics

W, H = 160, 120


def write_pair(folder: Path, calib: bool = True, gt_name: str = "disp0.pfm") -> Path:
    """A Middlebury-format pair of the synthetic world (doffs = 0, baseline in mm)."""
    left, right, depth, _, K = stereo(Scene(boxes=[Box(-1, 0.5, 5, 6, 1.0)], seed=5), W, H)
    folder.mkdir(parents=True, exist_ok=True)
    write_rgb_png(folder / "im0.png", left)
    write_rgb_png(folder / "im1.png", right)
    disp = (K[0, 0] * 0.5 / depth).astype(np.float32)
    disp[~np.isfinite(disp)] = np.inf  # Middlebury: inf = unknown
    write_pfm(folder / gt_name, disp)
    if calib:
        f, cx, cy = K[0, 0], K[0, 2], K[1, 2]
        (folder / "calib.txt").write_text(
            f"cam0=[{f} 0 {cx}; 0 {f} {cy}; 0 0 1]\ncam1=[{f} 0 {cx}; 0 {f} {cy}; 0 0 1]\n"
            f"doffs=0\nbaseline=500.0\nwidth={W}\nheight={H}\nndisp=64\nisint=0\n")
    return folder


def test_pfm_roundtrip(tmp_path: Path) -> None:
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    a[0, 0] = np.inf
    write_pfm(tmp_path / "x.pfm", a)
    assert np.array_equal(read_pfm(tmp_path / "x.pfm"), a)
    (tmp_path / "bad.pfm").write_bytes(b"P6\n1 1\n255\n\0\0\0")
    with pytest.raises(DataError, match="bad.pfm"):
        read_pfm(tmp_path / "bad.pfm")


def test_load_pair_and_split(tmp_path: Path) -> None:
    write_pair(tmp_path / "mb" / "Boxes-perfect")
    write_pair(tmp_path / "mb" / "Road-perfect", gt_name="disp0GT.pfm")
    pair = MiddleburyPair(tmp_path / "mb" / "Boxes-perfect")
    assert len(pair) == 1 and pair.calib.baseline_m == pytest.approx(0.5)
    frame = pair[0]
    assert frame.left.shape == (H, W, 3) and frame.depth.shape == (H, W)
    gt = pair.gt_disparity()
    assert np.isnan(gt).any() and np.nanmin(gt) > 0               # inf -> NaN (sky)
    assert np.nanmax(np.abs(pair.disparity_to_depth(gt) - frame.depth)) < 1e-3
    cfg = compose_cfg(["dataset=middlebury", f"dataset.root={tmp_path / 'mb'}"])
    seqs = resolve_split(cfg.dataset, "id_test")
    assert [s.name for s in seqs] == ["Boxes-perfect", "Road-perfect"]
    cfg.dataset.id_test = ["Nope*"]
    with pytest.raises(DataError, match="Nope"):
        resolve_split(cfg.dataset, "id_test")


def test_missing_or_corrupt_calib_names_the_file(tmp_path: Path) -> None:
    write_pair(tmp_path / "p", calib=False)
    with pytest.raises(DataError, match=r"calib\.txt: missing Middlebury calibration"):
        MiddleburyPair(tmp_path / "p")
    (tmp_path / "p" / "calib.txt").write_text("cam0=[1 0 0; 0 1 0; 0 0 1]\ndoffs=abc\n")
    with pytest.raises(DataError, match=r"calib\.txt: line 2 'doffs'"):
        MiddleburyPair(tmp_path / "p")
    (tmp_path / "p" / "calib.txt").write_text("cam0=[1 0 0; 0 1 0; 0 0 1]\ndoffs=0\n")
    with pytest.raises(DataError, match="missing keys"):
        MiddleburyPair(tmp_path / "p")


def test_disparity_metrics_hand_built() -> None:
    gt = np.array([[10.0, 10.0, 10.0, 10.0, np.nan]])
    pred = np.array([[10.5, 11.5, 13.0, np.nan, 3.0]])
    m = disparity_metrics(pred, gt, lambda d: 100.0 / d)
    assert m["bad_1"] == pytest.approx(0.75) and m["bad_2"] == pytest.approx(0.5)
    assert m["bad_4"] == pytest.approx(0.25) and m["valid_frac"] == pytest.approx(0.75)
    assert m["mae_disp_px"] == pytest.approx(5.0 / 3)


def test_stereo_accuracy_cli_on_middlebury(tmp_path: Path) -> None:
    write_pair(tmp_path / "mb" / "Boxes-perfect")
    run_cli(["experiment=stereo_accuracy", "profile=default", f"paths.root={tmp_path}",
             "dataset=middlebury", f"dataset.root={tmp_path / 'mb'}", "mlflow.enabled=false"],
            cwd=tmp_path)
    df = pd.read_csv(tmp_path / "results" / "default" / "middlebury" / "stereo_accuracy.csv")
    assert len(df) == 1 and df["sequence"][0] == "middlebury/Boxes-perfect"
    assert {"bad_1", "bad_2", "bad_4", "mae_disp_px", "mae_depth_m", "valid_frac"} <= set(df)
    assert df["bad_4"][0] < df["bad_1"][0] < 0.9 and df["valid_frac"][0] > 0.5
    report = (tmp_path / "results" / "default" / "middlebury" / "REPORT.md").read_text()
    assert "Stereo accuracy" in report


def test_stereo_accuracy_measures_a_trained_stereo_net(tmp_path: Path) -> None:
    """perception=stereo_net_trained: the learned net behind SGBM's disparity interface."""
    import torch

    from ipr_exp.training.stereo_module import StereoNetModule

    torch.manual_seed(0)
    module = StereoNetModule({"max_disp": 32, "channels": 4, "cost_channels": 2,
                              "dropout": 0.0})
    ckpt = tmp_path / "net.ckpt"
    torch.save({"hyper_parameters": dict(module.hparams), "state_dict": module.state_dict()},
               ckpt)
    write_pair(tmp_path / "mb" / "Boxes-perfect")
    run_cli(["experiment=stereo_accuracy", "profile=fast", f"paths.root={tmp_path}",
             "dataset=middlebury", f"dataset.root={tmp_path / 'mb'}", "mlflow.enabled=false",
             "perception@stereo_accuracy.perception=stereo_net_trained",
             f"stereo_accuracy.perception.checkpoint={ckpt}"], cwd=tmp_path)
    df = pd.read_csv(tmp_path / "results" / "fast" / "middlebury" / "stereo_accuracy.csv")
    assert list(df["method"]) == ["GA-Net-like", "SGBM"]  # the net beside the reference
    rates = df[["bad_1", "bad_2", "bad_4", "valid_frac"]]
    assert rates.apply(lambda c: c.between(0, 1)).all().all()
    assert (df["bad_4"] <= df["bad_1"]).all()
    # a checkpoint that is not a stereo net is refused with its name
    bad = tmp_path / "other.ckpt"
    torch.save({"hyper_parameters": {"architecture": "PixelIntrospectionNet"},
                "state_dict": {}}, bad)
    proc = run_cli(["experiment=stereo_accuracy", "profile=fast", f"paths.root={tmp_path}",
                    "dataset=middlebury", f"dataset.root={tmp_path / 'mb'}",
                    "mlflow.enabled=false",
                    "perception@stereo_accuracy.perception=stereo_net_trained",
                    f"stereo_accuracy.perception.checkpoint={bad}"], cwd=tmp_path, check=False)
    assert proc.returncode != 0 and "other.ckpt" in proc.stdout + proc.stderr
