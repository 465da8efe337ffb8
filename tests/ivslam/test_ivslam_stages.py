"""The ivslam stages end to end on ray-cast street sessions (no simulator needed)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from helpers import run_cli

from ipr_exp.data.street_scene import write_street_session


def test_ivslam_stages_on_street_sessions(tmp_path: Path) -> None:
    data = tmp_path / "data"
    for env, name, seed in (("train", "s000", 0), ("train", "s001", 1), ("test", "s002", 2)):
        write_street_session(data / env / name, 14, 160, 120, seed=seed, environment=env)
    run_cli(["experiment=ivslam", "profile=fast", f"paths.root={tmp_path}", "dataset=custom",
             f"dataset.root={data}", "dataset.train=[train/*]", "dataset.id_test=[test/*]",
             "dataset.ood_test=[]", "stages=[perceive,label,train,evaluate,report]"],
            cwd=tmp_path)
    res = tmp_path / "results" / "fast" / "custom"
    agg = pd.read_csv(res / "slam_aggregate.csv")
    # the street sessions have reference poses: the pose oracle row is there
    assert set(agg["method"]) == {"IV-SLAM", "ORB-SLAM", "IV-SLAM (pose oracle)"}
    assert {"delta_m", "trans_err_pct", "rot_err_deg_per_m", "failures", "distance_m",
            "mdbf_m"} <= set(agg.columns)
    per = pd.read_csv(res / "slam_per_trajectory.csv")
    assert len(per) == 6 and (per["trajectory"] == "test_s002").all()  # 3 methods x 2
    assert len(pd.read_csv(res / "feature_ranking.csv")) == 10
    recog = pd.read_csv(res / "slam_cost_recognition.csv")  # the learned cost vs the oracle
    assert list(recog["dataset"]) == ["challenging"] and (recog["edges"] > 0).all()
    assert recog["learned_auroc"].between(0, 1).all() or recog["learned_auroc"].isna().all()
    for png in ("slam_per_trajectory", "slam_trajectories", "slam_features", "feature_ranking"):
        assert (res / f"{png}.png").stat().st_size > 0
    tdir = res / "trajectories" / "challenging" / "test_s002"
    assert (tdir / "reference.tum").exists()
    assert list((tdir / "ORB-SLAM").glob("*.tum")) and list((tdir / "IV-SLAM").glob("*.tum"))
    work = tmp_path / "intermediate" / "fast" / "custom" / "ivslam"
    assert (work / "labels" / "index.csv").exists()
    assert (work / "model" / "costmap_net.pt").exists()
    report = (res / "REPORT.md").read_text()
    assert "IV-SLAM vs ORB-SLAM" in report
    # the cost-map net of another config is not resumed: its folder is emptied first
    stamp = (work / "model" / "fingerprint.txt").read_text()
    # the street sessions give labels, so the net was trained (not exported untrained)
    assert (work / "model" / "last.ckpt").exists() and (work / "model" / "done").exists()
    net = (work / "model" / "costmap_net.pt").read_bytes()
    proc = run_cli(["experiment=ivslam", "profile=fast", f"paths.root={tmp_path}",
                    "dataset=custom", f"dataset.root={data}", "dataset.train=[train/*]",
                    "dataset.id_test=[test/*]", "dataset.ood_test=[]", "stages=[train]",
                    "ivslam.introspection.lr=0.01"], cwd=tmp_path)
    assert (work / "model" / "fingerprint.txt").read_text() != stamp
    assert "another config, data or seed" in proc.stdout + proc.stderr
    assert (work / "model" / "costmap_net.pt").read_bytes() != net  # retrained at lr 0.01
    # a perceive log of a session the config no longer trains on (another dataset.train)
    # is left out of the labels instead of stopping the stage; a training session without
    # its log is named, with the stage that writes it
    fewer = ["experiment=ivslam", "profile=fast", f"paths.root={tmp_path}", "dataset=custom",
             f"dataset.root={data}", "dataset.train=[train/s000]", "dataset.id_test=[test/*]",
             "dataset.ood_test=[]", "stages=[label]"]
    run_cli(fewer, cwd=tmp_path)
    index = pd.read_csv(work / "labels" / "index.csv")
    assert len(index) > 0 and index["image"].str.contains("train_s000").all()
    (work / "perceive" / "train_s000.npz").unlink()
    proc = run_cli(fewer, cwd=tmp_path, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "train_s000.npz" in out and "'perceive' stage" in out


def test_leave_one_out_holdout_selects_train_and_test(tmp_path: Path) -> None:
    from helpers import compose_cfg

    from ipr_exp.experiments.ivslam import test_sequences, train_sequences

    data = tmp_path / "data"
    for env, name in (("train", "s000"), ("train", "s001"), ("test", "s002")):
        write_street_session(data / env / name, 2, 64, 48, environment=env)
    cfg = compose_cfg(["experiment=ivslam", "profile=fast", "dataset=custom",
                       f"dataset.root={data}", "dataset.train=[train/*]",
                       "dataset.id_test=[test/*]", "dataset.ood_test=[]",
                       "ivslam.holdout=train/s001"])
    assert [s.name for s in train_sequences(cfg)] == ["s000", "s002"]
    assert [(d, s.name) for d, s in test_sequences(cfg)] == [("challenging", "s001")]

