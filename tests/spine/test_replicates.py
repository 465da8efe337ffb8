"""Replicates across seeds (issue 30, item 1): the aggregate, the claims and the sweep."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import run_cli
from scipy import stats

from ipr_exp.replicates.aggregate import aggregate, seed_folders
from ipr_exp.replicates.claims import FAILS, HOLDS, INCONCLUSIVE, Claim, t_interval, verdict
from ipr_exp.replicates.metrics import read_seed_metrics

#: per seed: IPr's and the Ensemble's ID NLL, IV-SLAM's and ORB-SLAM's errors
NLL = {0: (1.0, 2.0), 1: (1.2, 2.1), 2: (0.9, 2.3)}    # IPr lower at every seed: holds
SLAM = {0: (10.0, 9.0), 1: (12.0, 13.0), 2: (9.5, 9.0)}  # spans 0: inconclusive
EASY = {0: (2.0, 2.0), 1: (2.05, 2.0), 2: (1.98, 2.0)}  # within 10 % of ORB: parity holds
TIME = {0: 5.0, 1: 6.0, 2: 5.5}                          # 5-6x, not over 15x: fails


def _write_seed(folder: Path, seed: int) -> None:
    folder.mkdir(parents=True)
    ipr, ens = NLL[seed]
    pd.DataFrame({"method": ["IPr", "Ensemble", "MCDropout"], "nll": [ipr, ens, ens + 1],
                  "f1": [0.7, 0.72, 0.6]}).to_csv(folder / "failure_prediction_id.csv",
                                                  index=False)
    pd.DataFrame({"method": ["IPr", "Ensemble", "MCDropout"],
                  "time_ratio_vs_ipr": [1.0, TIME[seed], TIME[seed] + 1]}).to_csv(
        folder / "compute_cost.csv", index=False)
    rows = []
    for dataset, table in (("challenging", SLAM), ("easy", EASY)):
        iv, orb = table[seed]
        rows += [{"method": "ORB-SLAM", "dataset": dataset, "trans_err_pct": orb},
                 {"method": "IV-SLAM", "dataset": dataset, "trans_err_pct": iv}]
    pd.DataFrame(rows).to_csv(folder / "slam_aggregate.csv", index=False)
    pd.DataFrame([{"split": "ID", "reference": "ground_truth", "method": m,
                   "false_per_100m": f, "missed_per_100m": 10.0 + seed}
                  for m, f in (("SGBM", 100.0), ("SGBM + introspection", 50.0))]
                 + [{"split": "ID", "reference": "supervisory", "method": "SGBM",
                     "false_per_100m": 1e6, "missed_per_100m": 0.0}]).to_csv(
        folder / "ivoa_obstacle_errors.csv", index=False)


def _claims(df: pd.DataFrame) -> dict[str, dict]:
    return {r["claim"]: r for r in df.to_dict("records")}


def test_interval_and_verdicts_on_known_cases() -> None:
    v = np.array([1.0, 2.0, 4.0])
    mean, lo, hi = t_interval(v, 0.95)
    half = stats.t.ppf(0.975, 2) * v.std(ddof=1) / math.sqrt(3)
    assert (mean, lo, hi) == pytest.approx((7 / 3, 7 / 3 - half, 7 / 3 + half))
    assert math.isnan(t_interval(np.array([1.0, np.nan]))[1])  # one seed: no interval
    less = Claim("a < b", "", "a", "b")
    assert verdict(less, -2, -1) == HOLDS and verdict(less, 1, 2) == FAILS
    assert verdict(less, -1, 1) == INCONCLUSIVE and verdict(less, np.nan, np.nan) == INCONCLUSIVE
    par = Claim("a = b", "", "a", "b", direction="parity", margin=0.1)
    assert verdict(par, -0.1, 0.1, scale=2.0) == HOLDS
    assert verdict(par, 0.3, 0.5, scale=2.0) == FAILS
    assert verdict(par, -0.1, 0.5, scale=2.0) == INCONCLUSIVE
    with pytest.raises(ValueError, match="level"):
        t_interval(v, 1.5)


def test_aggregate_gives_the_known_claims(tmp_path: Path) -> None:
    for s in NLL:
        _write_seed(tmp_path / f"seed{s}", s)
    (tmp_path / "seedx").mkdir()  # not a seed folder
    assert list(seed_folders(tmp_path)) == [0, 1, 2]
    out = aggregate(tmp_path)
    m = out["metrics"].set_index("metric")
    assert m.loc["stereo/ID/IPr/nll", "mean"] == pytest.approx(np.mean([1.0, 1.2, 0.9]))
    assert m.loc["stereo/ID/IPr/nll", "seeds"] == 3
    assert "seed1: 1.2" in m.loc["stereo/ID/IPr/nll", "values"]
    # only the ground-truth reference's obstacle rows are headline metrics
    assert m.loc["ivoa_errors/ID/SGBM/false_per_100m", "mean"] == 100.0
    p = out["paired"].set_index("metric")
    d = p.loc["stereo/ID/IPr/nll - stereo/ID/Ensemble/nll"]
    assert d["mean"] == pytest.approx(np.mean([-1.0, -0.9, -1.4]))
    assert d["ci_high"] < 0
    assert "stereo/ID/IPr/f1 - stereo/ID/MCDropout/f1" in p.index
    c = _claims(out["claims"])
    assert c["IPr's NLL is lower than the Ensemble's (ID)"]["verdict"] == HOLDS
    assert c["IPr's NLL is lower than MC-Dropout's (ID)"]["verdict"] == HOLDS
    assert c["IV-SLAM's translation error is lower than ORB-SLAM's (challenging)"][
        "verdict"] == INCONCLUSIVE
    easy = c["IV-SLAM equals ORB-SLAM on easy data (translation error within 10 %)"]
    assert easy["verdict"] == HOLDS
    assert c["The Ensemble's extra time is over 15x IPr's"]["verdict"] == FAILS
    assert c["The Ensemble's extra time is over 15x IPr's"]["estimate"] == pytest.approx(
        5.5 - 15)
    assert c["Acting on IVOA's introspection cuts false obstacles (ID)"]["verdict"] == HOLDS
    # a table no seed wrote: no estimate, inconclusive
    ood = c["IPr's NLL is lower than the Ensemble's (OOD)"]
    assert ood["seeds"] == 0 and ood["verdict"] == INCONCLUSIVE
    assert (tmp_path / "claims.md").exists() and "## The paper's claims" in (
        tmp_path / "REPORT.md").read_text()
    assert json.loads((tmp_path / "seeds.json").read_text()) == {
        "0": "seed0", "1": "seed1", "2": "seed2"}


def test_one_seed_decides_nothing_and_bad_folders_are_named(tmp_path: Path) -> None:
    _write_seed(tmp_path / "seed0", 0)
    out = aggregate(tmp_path, [0])
    assert set(out["claims"]["verdict"]) == {INCONCLUSIVE}
    with pytest.raises(FileNotFoundError, match="seed7"):
        aggregate(tmp_path, [0, 7])
    (tmp_path / "seed0" / "slam_aggregate.csv").write_text("method\nIV-SLAM\n")
    with pytest.raises(ValueError, match="slam_aggregate.csv: missing key column"):
        read_seed_metrics(tmp_path / "seed0")


def test_replicate_sweep_writes_seed_folders_the_aggregate_and_mlflow(tmp_path: Path) -> None:
    """The documented command, at profile=fast with 2 seeds. The seeds' tables are placed
    beforehand (known values) and the sweep runs the report stage only, so the aggregate
    it writes at the end has a known answer."""
    from mlflow.tracking import MlflowClient

    rep = tmp_path / "results" / "fast" / "replicates"
    for s in (0, 1):
        _write_seed(rep / f"seed{s}", s)
    run_cli(["-m", "seed=0,1", "replicates.enabled=true", "stages=[report]", "profile=fast",
             f"paths.root={tmp_path}"], cwd=tmp_path)
    for s in (0, 1):  # each job wrote its own seed's report, not the profile's
        assert (rep / f"seed{s}" / "REPORT.md").is_file()
    assert not (tmp_path / "results" / "fast" / "REPORT.md").exists()
    claims = _claims(pd.read_csv(rep / "claims.csv"))
    assert claims["IPr's NLL is lower than the Ensemble's (ID)"]["seeds"] == 2
    assert claims["IPr's NLL is lower than the Ensemble's (ID)"]["estimate"] == pytest.approx(
        -0.95)
    assert pd.read_csv(rep / "metrics.csv").set_index("metric").loc[
        "slam/easy/IV-SLAM/trans_err_pct", "seeds"] == 2
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ipr-exp")
    (sweep,) = client.search_runs([exp.experiment_id], "tags.run_kind = 'sweep'")
    assert sweep.data.metrics["claim00/estimate"] == pytest.approx(-0.95)
    assert sweep.data.tags["claim00"].startswith(claims[
        "IPr's NLL is lower than the Ensemble's (ID)"]["verdict"])
    arts = {a.path for a in client.list_artifacts(sweep.info.run_id, "replicates")}
    assert "replicates/claims.csv" in arts
    # a later plain run's REPORT.md shows the claims across seeds
    run_cli(["stages=[report]", "profile=fast", f"paths.root={tmp_path}"], cwd=tmp_path)
    report = (tmp_path / "results" / "fast" / "REPORT.md").read_text()
    assert "## The paper's claims across seeds" in report and "seeds 0, 1" in report


def test_a_plain_runs_folder_joins_as_a_seed_from_the_command_line(tmp_path: Path,
                                                                   capsys) -> None:
    from ipr_exp.replicates.__main__ import main

    rep = tmp_path / "results" / "default" / "replicates"
    for s in (1, 2):
        _write_seed(rep / f"seed{s}", s)
    _write_seed(tmp_path / "plain", 0)
    assert main([str(rep), "--also", f"0={tmp_path / 'plain'}"]) == 0
    assert "holds" in capsys.readouterr().out
    assert json.loads((rep / "seeds.json").read_text()) == {
        "0": "../../../plain", "1": "seed1", "2": "seed2"}
    claims = _claims(pd.read_csv(rep / "claims.csv"))
    assert claims["IPr's NLL is lower than the Ensemble's (ID)"]["seeds"] == 3
    assert main([str(rep), "--also", "x"]) == 2
    assert "expected SEED=FOLDER" in capsys.readouterr().err
    assert main([str(rep), "--also", f"1={tmp_path / 'plain'}"]) == 2  # seed 1 twice
