"""MLflow runs: job and nested stage runs, tags, params, FAILED status on a crash."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import compose_cfg
from mlflow.tracking import MlflowClient

from ipr_exp.cli import validate
from ipr_exp.tracking import Tracker, data_hash, flatten_config


def _cfg(tmp_path: Path):
    return validate(compose_cfg([f"paths.root={tmp_path}", "profile=fast"]))


def test_flatten_config_nests_with_dots() -> None:
    flat = flatten_config({"a": {"b": 1, "c": [1, 2]}, "d": "x", "e": {}})
    assert flat == {"a.b": "1", "a.c": "[1, 2]", "d": "x", "e": "{}"}


def test_data_hash_changes_with_content(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "meta.json").write_text('{"seed": 0}')
    first = data_hash(tmp_path)
    assert first == data_hash(tmp_path)
    (tmp_path / "s" / "meta.json").write_text('{"seed": 1}')
    assert data_hash(tmp_path) != first
    assert data_hash(tmp_path / "absent") == "missing"


def test_job_and_stage_runs(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    tracker = Tracker(cfg)
    with tracker.job():
        with tracker.stage("simulate"):
            tracker.log_metrics({"frames": 12})
            tracker.set_tag("data_hash", "abc")
    client = MlflowClient(str(cfg.mlflow.tracking_uri))
    assert (tmp_path / "mlflow.db").exists()
    job = client.get_run(tracker.job_run_id)
    assert job.info.status == "FINISHED"
    assert job.data.tags["profile"] == "fast"
    assert job.data.tags["data_hash"] == "abc"
    assert {"git_commit", "git_dirty"} <= set(job.data.tags)
    assert job.data.params["sim.width"] == "160"
    children = client.search_runs([job.info.experiment_id],
                                  f"tags.`mlflow.parentRunId` = '{job.info.run_id}'")
    assert [c.data.tags["mlflow.runName"] for c in children] == ["simulate"]
    assert children[0].data.metrics["frames"] == 12


def test_crashing_stage_is_marked_failed_and_keeps_its_metrics(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    tracker = Tracker(cfg)
    with pytest.raises(RuntimeError), tracker.job(), tracker.stage("train"):
        tracker.log_metrics({"epoch_loss": 0.5})
        raise RuntimeError("boom")
    client = MlflowClient(str(cfg.mlflow.tracking_uri))
    job = client.get_run(tracker.job_run_id)
    assert job.info.status == "FAILED"
    (stage,) = client.search_runs([job.info.experiment_id],
                                  f"tags.`mlflow.parentRunId` = '{job.info.run_id}'")
    assert stage.info.status == "FAILED"
    assert stage.data.metrics["epoch_loss"] == 0.5


def test_tracking_uri_env_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    uri = f"sqlite:///{tmp_path / 'elsewhere.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    cfg = _cfg(tmp_path)
    assert cfg.mlflow.tracking_uri == uri


def test_disabled_tracker_writes_nothing(tmp_path: Path) -> None:
    cfg = validate(compose_cfg([f"paths.root={tmp_path}", "mlflow.enabled=false"]))
    tracker = Tracker(cfg)
    with tracker.job(), tracker.stage("report"):
        tracker.log_metrics({"x": 1})
    assert not (tmp_path / "mlflow.db").exists()
