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


def test_every_file_a_stage_writes_is_stamped_with_what_made_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13 item 4: each table says which data, config and commit made it."""
    def evaluate(ctx: pipeline.StageContext) -> None:
        (ctx.results_dir / "ivoa_classification.csv").write_text("class\nFP\n")
        (ctx.results_dir / "ivoa_confusion.png").write_bytes(b"\x89PNG")

    def train(ctx: pipeline.StageContext) -> None:
        ctx.tracker.log_metrics({"loss": 1.0})

    monkeypatch.setattr(pipeline, "part_stages",
                        lambda part: {"train": train, "evaluate": evaluate})
    data = tmp_path / "own"
    data.mkdir()
    (data / "meta.json").write_text("{}")

    def run(*extra: str) -> dict:
        cfg = validate(compose_cfg([f"paths.root={tmp_path}", "profile=fast",
                                    "experiment=ivoa", "stages=[train,evaluate]",
                                    "mlflow.enabled=false", "dataset=custom",
                                    f"dataset.root={data}", *extra]))
        pipeline.run_pipeline(cfg, Tracker(cfg))
        return json.loads((Path(cfg.paths.results_dir) / "provenance.json").read_text())

    first = run()
    assert set(first) == {"ivoa_classification.csv", "ivoa_confusion.png", "ivoa_metrics.json"}
    table = first["ivoa_classification.csv"]
    assert table["stage"] == "ivoa/evaluate" and table["dataset"] == "custom"
    assert first["ivoa_metrics.json"]["stage"] == "ivoa/evaluate"
    assert len(table["data_hash"]) == 16 and len(table["config_hash"]) == 12
    assert table["git_commit"]
    # results of a non-simulated dataset live in their own folder
    assert (tmp_path / "results" / "fast" / "custom" / "provenance.json").exists()
    # another seed is another config; other data is another data hash
    assert run("seed=3")["ivoa_classification.csv"]["config_hash"] != table["config_hash"]
    (data / "meta.json").write_text('{"changed": true}')
    assert run()["ivoa_classification.csv"]["data_hash"] != table["data_hash"]


def test_a_parallel_sweeps_thread_share_caps_the_configured_torch_threads() -> None:
    """joblib gives each of a parallel sweep's workers OMP_NUM_THREADS = cores / jobs; the
    configured ``trainer.num_threads`` must not override it upwards (two jobs of 2 threads
    on 2 cores ran ~10x slower), and nothing changes where it is unset."""
    from omegaconf import OmegaConf

    from ipr_exp.pipeline import torch_threads

    cfg = OmegaConf.create({"trainer": {"num_threads": 2}})
    assert torch_threads(cfg, {}) == 2
    assert torch_threads(cfg, {"OMP_NUM_THREADS": "1"}) == 1
    assert torch_threads(cfg, {"OMP_NUM_THREADS": "8"}) == 2
    assert torch_threads(cfg, {"OMP_NUM_THREADS": "junk"}) == 2
    assert torch_threads(OmegaConf.create({"trainer": {"num_threads": 0}}),
                         {"OMP_NUM_THREADS": "1"}) == 1
    assert torch_threads(OmegaConf.create({}), {}) == 0
