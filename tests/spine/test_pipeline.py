"""Stage ordering, part stage registry and the status file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import compose_cfg

from ipr_exp import pipeline
from ipr_exp.cli import validate
from ipr_exp.tracking import Tracker


def test_ordered_stages_follow_the_pipeline() -> None:
    assert pipeline.ordered_stages(["report", "train", "simulate", "train"]) == [
        "simulate", "train", "report"]


def test_parts_without_module_have_no_stages() -> None:
    assert pipeline.part_stages("no_such_part") == {}


def test_runs_part_stages_in_order_and_records_status(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []

    def fake_train(ctx: pipeline.StageContext) -> None:
        calls.append(f"{ctx.part}:train")
        ctx.tracker.log_metrics({"loss": 0.25, "diverged": float("nan")})
        (ctx.part_work_dir() / "model.txt").write_text("trained")

    def fake_evaluate(ctx: pipeline.StageContext) -> None:
        calls.append(f"{ctx.part}:evaluate")
        assert (ctx.part_work_dir() / "model.txt").read_text() == "trained"
        # A stage in progress is "running" on disk, not absent (issue 13, item 2).
        now = json.loads((ctx.results_dir / "pipeline_status.json").read_text())
        assert now["evaluate"]["ivoa"]["state"] == "running"
        assert not list(ctx.results_dir.glob(".*.tmp"))  # written by rename

    registry = {"ivoa": {"train": fake_train, "evaluate": fake_evaluate}}
    monkeypatch.setattr(pipeline, "part_stages", lambda part: registry.get(part, {}))
    cfg = validate(compose_cfg([f"paths.root={tmp_path}", "profile=fast",
                                "experiment.parts=[ivoa,ivslam]",
                                "stages=[evaluate,train]", "mlflow.enabled=false"]))
    summary = pipeline.run_pipeline(cfg, Tracker(cfg))
    assert calls == ["ivoa:train", "ivoa:evaluate"]
    assert summary == {"train": {"ivoa": "done", "ivslam": "not implemented"},
                       "evaluate": {"ivoa": "done", "ivslam": "not implemented"}}
    status = json.loads((tmp_path / "results" / "fast" / "pipeline_status.json").read_text())
    assert status["train"]["ivoa"]["state"] == "done"
    assert status["evaluate"]["ivslam"]["state"] == "not implemented"
    metrics = json.loads((tmp_path / "results" / "fast" / "ivoa_metrics.json").read_text())
    assert metrics == {"train": {"loss": 0.25}, "evaluate": {}}


def test_failed_stage_is_recorded_and_raised(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(ctx: pipeline.StageContext) -> None:
        raise ValueError("bad label file")

    monkeypatch.setattr(pipeline, "part_stages", lambda part: {"label": broken})
    cfg = validate(compose_cfg([f"paths.root={tmp_path}", "profile=fast",
                                "experiment=ivoa", "stages=[label]", "mlflow.enabled=false"]))
    with pytest.raises(ValueError, match="bad label file"):
        pipeline.run_pipeline(cfg, Tracker(cfg))
    status = json.loads((tmp_path / "results" / "fast" / "pipeline_status.json").read_text())
    assert status["label"]["ivoa"]["state"] == "failed"
