"""A real fast run: simulate to report, MLflow runs, the notebook, and CLI errors."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import nbformat
import pandas as pd
import pytest
from helpers import REPO, run_cli, sim_data
from mlflow.tracking import MlflowClient
from nbclient import NotebookClient

pytestmark = pytest.mark.slow


def test_fast_run_leaves_report_tables_and_figures(fast_run: Path) -> None:
    results = fast_run / "results" / "fast"
    summary = pd.read_csv(results / "dataset_summary.csv")
    assert list(summary["split"]) == ["train", "train", "id_test", "ood_test"]
    assert set(summary["environment"]) == {"city", "neighborhood"}
    assert (summary["frames"] == 12).all()
    assert (summary["distance_m"] > 1.0).all()
    assert (results / "dataset_samples.png").stat().st_size > 10_000
    metrics = json.loads((results / "dataset_metrics.json").read_text())
    assert metrics["train_frames"] == 24
    report = (results / "REPORT.md").read_text()
    assert "## Dataset" in report and "![dataset_samples](dataset_samples.png)" in report
    status = json.loads((results / "pipeline_status.json").read_text())
    assert status["simulate"]["shared"]["state"] == "done"
    assert status["report"]["shared"]["state"] == "done"


def test_fast_run_is_tracked_in_mlflow(fast_run: Path) -> None:
    client = MlflowClient(f"sqlite:///{fast_run / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ipr-exp")
    (job,) = client.search_runs([exp.experiment_id], "tags.run_kind = 'job'")
    assert job.info.status == "FINISHED"
    assert job.data.tags["profile"] == "fast"
    assert len(job.data.tags["data_hash"]) == 16
    stages = client.search_runs([exp.experiment_id],
                                f"tags.`mlflow.parentRunId` = '{job.info.run_id}'")
    names = {s.data.tags["mlflow.runName"] for s in stages}
    assert {"simulate", "report"} <= names
    artifacts = {a.path for a in client.list_artifacts(job.info.run_id)}
    assert "config.yaml" in artifacts


def test_rerun_reuses_the_rendered_data(fast_run: Path) -> None:
    session = sim_data(fast_run) / "city" / "s000"
    before = {p: p.stat().st_mtime_ns for p in session.rglob("*.png")}
    run_cli(["profile=fast", "stages=[simulate]", f"paths.root={fast_run}"], cwd=fast_run)
    after = {p: p.stat().st_mtime_ns for p in session.rglob("*.png")}
    assert before == after


def test_notebook_executes_on_the_fast_results(fast_run: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IPR_EXP_RESULTS", str(fast_run / "results" / "fast"))
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{fast_run / 'mlflow.db'}")
    nb = nbformat.read(REPO / "notebooks" / "paper_results.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(fast_run)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []))
    assert "tables" in text and "runs" in text
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images, "the notebook drew no figure"


@pytest.mark.parametrize("args,needle", [
    (["sim.widht=64"], "widht"),
    (["experiment=ivsalm"], "ivsalm"),
    (["dataset=custom", "dataset.root=/definitely/not/here"], "dataset.root"),
])
def test_cli_errors_name_the_key(tmp_path: Path, args: list[str], needle: str) -> None:
    proc = run_cli([*args, f"paths.root={tmp_path}"], cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert needle in proc.stdout + proc.stderr


def test_ingest_names_a_missing_image(fast_run: Path, tmp_path: Path) -> None:
    """A user's own data with a missing frame: the ingest stage names the file."""
    own = tmp_path / "own"
    shutil.copytree(sim_data(fast_run) / "city" / "s000", own / "site" / "run1")
    (own / "site" / "run1" / "image_3" / "000004.png").unlink()
    proc = run_cli(["dataset=custom", f"dataset.root={own}", "dataset.train=[site/*]",
                    "dataset.id_test=[]", "dataset.ood_test=[]", "stages=[simulate]",
                    f"paths.root={tmp_path}"], cwd=tmp_path, check=False,
                   env={"PYTHONWARNINGS": "ignore"})
    assert proc.returncode != 0
    assert "000004.png" in proc.stdout + proc.stderr
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ipr-exp")
    (job,) = client.search_runs([exp.experiment_id], "tags.run_kind = 'job'")
    assert job.info.status == "FAILED"


def test_degenerate_tables_are_said_above_them_and_tagged(fast_run: Path) -> None:
    results = fast_run / "results" / "fast"
    path = results / "degenerate.json"
    recorded = json.loads(path.read_text()) if path.exists() else {}
    ivslam = json.loads((results / "ivslam_metrics.json").read_text())
    if ivslam["train"]["train_items"] == 0:  # the cost-map net was exported untrained
        assert "slam_aggregate" in recorded
    report = (results / "REPORT.md").read_text()
    client = MlflowClient(f"sqlite:///{fast_run / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ipr-exp")
    jobs = client.search_runs([exp.experiment_id], "tags.run_kind = 'job'")  # reruns too
    for stem, reasons in recorded.items():
        section = report.split(f"(`{stem}.csv`)")[0].rsplit("## ", 1)[-1]
        assert "This table is degenerate" in section and reasons[0] in section, stem
        assert any(f"degenerate.{stem}" in j.data.tags for j in jobs), stem


def test_log_is_readable(fast_run: Path) -> None:
    """Issue 13 item 7: no Lightning tips, no per-file trajectory lines; Lightning's own
    lines still reach the job log (through Hydra's handlers, once)."""
    logs = sorted(fast_run.glob("outputs/fast/*/*/cli.log"))
    assert logs
    text = logs[0].read_text()
    assert "litlogger" not in text and "Trajectory saved" not in text
    assert "lightning.pytorch" in text  # e.g. "`Trainer.fit` stopped"
    # Off a terminal, progress is plain log lines, not a bar redrawn with carriage returns.
    console = (fast_run / "console.txt").read_text()
    assert "\r" not in console and "\r" not in text
    assert "deprecated" not in console and "OpenGL_accelerate" not in console
    assert re.search(r"sim shard 0/1: \d+/\d+ frame", text)
    # issue 26 item 9: a fresh fast paper run is a short console with no Python warnings
    # (Lightning's per-fit banner stays in the job's log file, checked above)
    lines = [ln for ln in console.splitlines() if ln.strip()]
    assert len(lines) <= 60, "\n".join(lines)
    warned = [ln for ln in lines if re.search(r"\.py:\d+: ", ln)]
    assert not warned, warned
    assert "GPU available" not in console and "GPU available" in text


def test_every_table_of_the_fast_run_says_what_made_it(fast_run: Path) -> None:
    results = fast_run / "results" / "fast"
    prov = json.loads((results / "provenance.json").read_text())
    tables = sorted(p.name for p in results.glob("*.csv"))
    assert tables and set(tables) <= set(prov)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                            text=True, check=True).stdout.strip()
    data = {prov[t]["data_hash"] for t in tables}
    assert len(data) == 1  # one dataset made every table
    assert {prov[t]["git_commit"] for t in tables} == {commit}
    assert prov["slam_aggregate.csv"]["stage"] == "ivslam/evaluate"
    assert "data `sim` (hash" in (results / "REPORT.md").read_text()
    assert "come from different data" not in (results / "REPORT.md").read_text()


def test_another_dataset_does_not_overwrite_the_simulated_results(fast_run: Path,
                                                                  tmp_path: Path) -> None:
    """Issue 13 item 4: a custom dataset's summary used to replace the simulated one
    next to IVOA tables computed on simulated data."""
    shutil.copytree(fast_run / "results" / "fast", tmp_path / "results" / "fast")
    own = tmp_path / "own"
    shutil.copytree(sim_data(fast_run) / "city" / "s000", own / "site" / "run1")
    before = (tmp_path / "results" / "fast" / "dataset_summary.csv").read_bytes()
    run_cli(["dataset=custom", f"dataset.root={own}", "dataset.train=[site/*]",
             "dataset.id_test=[]", "dataset.ood_test=[]", "stages=[simulate,report]",
             "profile=fast", f"paths.root={tmp_path}"], cwd=tmp_path)
    assert (tmp_path / "results" / "fast" / "dataset_summary.csv").read_bytes() == before
    custom = tmp_path / "results" / "fast" / "custom"
    report = (custom / "REPORT.md").read_text()
    assert "data `custom` (hash" in report
    assert "ivoa_classification" not in {p.stem for p in custom.glob("*.csv")}
