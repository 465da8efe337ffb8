"""Hydra multirun: a sweep run in MLflow with each job as a child, also with 2 parallel jobs."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import run_cli
from mlflow.tracking import MlflowClient


def _children(client: MlflowClient, exp_id: str, parent: str) -> list:
    return client.search_runs([exp_id], f"tags.`mlflow.parentRunId` = '{parent}'")


@pytest.mark.parametrize("launcher", [[], ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]],
                         ids=["basic", "joblib"])
def test_sweep_nests_jobs_under_one_parent(tmp_path: Path, launcher: list[str]) -> None:
    run_cli(["-m", "seed=0,1", "stages=[report]", "profile=fast", f"paths.root={tmp_path}",
             *launcher], cwd=tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ipr-exp")
    (sweep,) = client.search_runs([exp.experiment_id], "tags.run_kind = 'sweep'")
    assert sweep.info.status == "FINISHED"
    jobs = _children(client, exp.experiment_id, sweep.info.run_id)
    assert sorted(j.data.params["seed"] for j in jobs) == ["0", "1"]
    for job in jobs:
        assert job.info.status == "FINISHED"
        assert job.data.tags["run_kind"] == "job"
        (stage,) = _children(client, exp.experiment_id, job.info.run_id)
        assert stage.data.tags["mlflow.runName"] == "report"
    # both jobs wrote into the same results folder of the profile
    assert (tmp_path / "results" / "fast" / "REPORT.md").exists()
