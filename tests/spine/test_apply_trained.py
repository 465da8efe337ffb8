"""Evaluate without retraining (issue 30, item 4): a run applies another run's trained
parts to its own test splits, fits nothing, and on the trained run's own data gives the
trained run's numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import compose_cfg, run_cli

from ipr_exp.cli import ConfigError, validate

pytestmark = pytest.mark.slow

APPLY = "stages=[simulate,perceive,label,evaluate,report]"


def _fingerprints(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.is_file()}


def _numbers(path: Path, keys: list[str]) -> pd.DataFrame:
    df = pd.read_csv(path)
    num = df.select_dtypes("number").columns
    return df.set_index(keys)[[c for c in num if c not in keys]].sort_index()


def test_trained_parts_applied_to_the_same_data_give_the_trained_runs_tables(
        fast_run: Path, tmp_path: Path) -> None:
    trained = fast_run / "intermediate" / "fast"
    before = _fingerprints(trained)
    proc = run_cli(["experiment=paper", "profile=fast", APPLY, f"paths.root={tmp_path}",
                    f"paths.sim_dir={fast_run / 'simdata'}", f"paths.trained_dir={trained}"],
                   cwd=tmp_path)
    assert "nothing is fitted" in proc.stdout + proc.stderr
    out = tmp_path / "results" / "fast" / "applied" / "seed0"
    ref = fast_run / "results" / "fast"
    for stem, keys in (("failure_prediction_id", ["method"]),
                       ("failure_prediction_ood", ["method"]),
                       ("ivoa_classification", ["split", "reference", "class"]),
                       ("slam_aggregate", ["dataset", "method"])):
        got, want = _numbers(out / f"{stem}.csv", keys), _numbers(ref / f"{stem}.csv", keys)
        assert list(got.index) == list(want.index), stem
        drop = [c for c in got.columns if "seconds" in c or c.endswith("_ms")]
        np.testing.assert_allclose(got.drop(columns=drop).to_numpy(float),
                                   want.drop(columns=drop).to_numpy(float), rtol=1e-5,
                                   atol=1e-7, equal_nan=True, err_msg=stem)
    acc = pd.read_csv(out / "perception_accuracy.csv")
    assert acc.loc[acc["method"] == "GA-Net-like", "weights"].str.startswith(
        "applied from").all()
    # nothing was fitted: the trained run's files are untouched, and this run holds no
    # checkpoint of its own
    assert _fingerprints(trained) == before
    work = tmp_path / "intermediate" / "fast" / "applied" / "seed0"
    assert not [p for p in work.rglob("*") if p.suffix in (".ckpt", ".pt")]
    assert not (work / "ivslam" / "labels").exists()


def test_applying_trained_parts_refuses_a_train_stage_and_a_missing_folder(
        tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="drop 'train' from stages"):
        validate(compose_cfg(["profile=fast", f"paths.trained_dir={tmp_path}"]))
    with pytest.raises(ConfigError, match="is not a folder"):
        validate(compose_cfg(["profile=fast", APPLY,
                              f"paths.trained_dir={tmp_path / 'nope'}"]))
    (tmp_path / "ivoa").mkdir()
    with pytest.raises(ConfigError, match="holds no trained stereo_uncertainty, ivslam"):
        validate(compose_cfg(["profile=fast", APPLY, f"paths.trained_dir={tmp_path}"]))
    cfg = validate(compose_cfg(["profile=fast", APPLY, "experiment=ivoa", "seed=3",
                                f"paths.trained_dir={tmp_path}"]))
    assert cfg.paths.results_dir.endswith("results/fast/applied/seed3")
    assert cfg.paths.work_dir.endswith("intermediate/fast/applied/seed3")
