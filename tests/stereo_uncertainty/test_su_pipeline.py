"""The whole part through the real console script on a tiny hand-made dataset (no simulator)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch
from helpers import run_cli

sys.path.insert(0, str(Path(__file__).parent))
from su_checks import check_results  # noqa: E402

TINY = [
    "stereo_uncertainty.perception.max_disp=16", "stereo_uncertainty.perception.channels=4",
    "stereo_uncertainty.perception.cost_channels=2",
    "stereo_uncertainty.schedule.crop_height=32", "stereo_uncertainty.schedule.crop_width=48",
    "stereo_uncertainty.schedule.stereo_epochs=1",
    "stereo_uncertainty.schedule.introspection_epochs=2",
    "stereo_uncertainty.schedule.train_frames_per_session=3",
    "stereo_uncertainty.schedule.eval_frames_per_session=2",
]


def test_pipeline_on_handmade_data_writes_tables_figures_and_mlflow(
        stereo_root: Path, tmp_path: Path) -> None:
    args = ["experiment=stereo_uncertainty", "profile=fast", f"paths.root={tmp_path}",
            "dataset.generate=false", f"dataset.root={stereo_root}",
            "dataset.train=[city/s000,city/s001]", "dataset.id_test=[city/s002]",
            "dataset.ood_test=[neighborhood/*]",
            "stages=[perceive,label,train,evaluate,report]", *TINY]
    proc = run_cli(args, cwd=tmp_path)
    # a user's dataset that names no held-out calibration sessions: no conformal table,
    # and the log says why
    check_results(tmp_path / "results" / "fast", conformal=False)
    assert "no conformal calibration sessions" in proc.stdout + proc.stderr
    work = tmp_path / "intermediate" / "fast" / "stereo_uncertainty"
    assert (work / "stereo_net" / "member2" / "last.ckpt").exists()
    assert (work / "pixel_net" / "member2" / "last.ckpt").exists()
    assert (tmp_path / "mlflow.db").exists()
    results = tmp_path / "results" / "fast"
    acc = pd.read_csv(results / "perception_accuracy.csv")
    assert set(acc["method"]) == {"GA-Net-like", "Ensemble member 0", "Ensemble member 1",
                                  "Ensemble member 2", "KG", "SGBM"}
    assert set(acc["split"]) == {"id_test", "ood_test"}
    # F is member 0: one net, one row of numbers
    f, m0 = (acc[(acc["method"] == n) & (acc["split"] == "id_test")].iloc[0]
             for n in ("GA-Net-like", "Ensemble member 0"))
    assert f["epe"] == pytest.approx(m0["epe"], rel=1e-6)
    # the table says where F came from (issue 30: a seed that trains its own F is weaker)
    assert f["weights"] == "trained in this run" == m0["weights"]
    assert acc.loc[acc["method"].isin(["KG", "SGBM"]), "weights"].isna().all()
    for col in ("ause_m", "aurg_m", "auroc"):
        assert col in pd.read_csv(results / "failure_prediction_id.csv")
    assert (results / "failure_sparsification.png").stat().st_size > 1000
    assert (results / "stereo_learning_curve.png").stat().st_size > 1000

    # the stale-checkpoint case: another learning rate retrains, it never reloads
    ckpt = work / "stereo_net" / "member0" / "last.ckpt"
    stamp = (ckpt.parent / "fingerprint.txt").read_text()
    before = torch.load(ckpt, weights_only=False)["state_dict"]
    rerun = [a for a in args if not a.startswith("stages=")]
    run_cli([*rerun, "stages=[perceive]", "stereo_uncertainty.schedule.stereo_lr=0.5"],
            cwd=tmp_path)
    assert (ckpt.parent / "fingerprint.txt").read_text() != stamp
    after = torch.load(ckpt, weights_only=False)["state_dict"]
    assert any(not torch.equal(before[k], after[k]) for k in before)

    # exported members are what the next run starts from, when they match its data
    weights = tmp_path / "weights"
    run_cli([*rerun, "stages=[perceive]", f"stereo_uncertainty.weights.export={weights}"],
            cwd=tmp_path)
    assert (weights / "provenance.json").exists() and (weights / "member2.pt").exists()
    proc = run_cli([*rerun, "stages=[perceive]", f"stereo_uncertainty.weights.init={weights}"],
                   cwd=tmp_path)
    assert "from the committed weights" in proc.stdout + proc.stderr
    used = json.loads((work / "perceive" / "stereo_members.json").read_text())
    assert [Path(p).name for p in used] == ["member0.pt", "member1.pt", "member2.pt"]
