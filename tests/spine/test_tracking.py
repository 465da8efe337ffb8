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


def test_data_hash_reads_image_content_not_only_sizes(tmp_path: Path) -> None:
    """Issue 30, item 6: a frame rewritten with other bytes of the same size is seen
    (its head, or all of it for the sampled files)."""
    from ipr_exp.tracking import HEAD_BYTES, SAMPLE_EVERY

    img = tmp_path / "s" / "image_2"
    img.mkdir(parents=True)
    for i in range(SAMPLE_EVERY + 1):
        (img / f"{i:06d}.png").write_bytes(bytes(2 * HEAD_BYTES))
    first = data_hash(tmp_path)
    head = bytearray(2 * HEAD_BYTES)
    head[10] = 1
    (img / "000003.png").write_bytes(bytes(head))  # same size, other head
    assert data_hash(tmp_path) != first
    (img / "000003.png").write_bytes(bytes(2 * HEAD_BYTES))
    assert data_hash(tmp_path) == first
    tail = bytearray(2 * HEAD_BYTES)
    tail[-1] = 1
    (img / "000000.png").write_bytes(bytes(tail))  # the sampled file is hashed whole
    assert data_hash(tmp_path) != first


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


_HOLD_RUNS = """
import sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
from helpers import compose_cfg
from ipr_exp.cli import validate
from ipr_exp.tracking import Tracker
cfg = validate(compose_cfg(["paths.root={root}", "profile=fast"]))
tracker = Tracker(cfg)
with tracker.job():
    with tracker.stage("simulate"):
        print("ready", flush=True)
        time.sleep(600)
"""


def test_runs_of_a_killed_job_are_ended_by_the_next_job(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """kill -9 leaves the job and stage runs RUNNING; the next job on the store marks them
    KILLED with the reason, and leaves runs of live processes alone."""
    import os
    import signal
    import subprocess
    import sys

    # mlflow.set_tracking_uri (earlier tests) exports the URI; this test wants its own store.
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    script = _HOLD_RUNS.format(tests=str(Path(__file__).resolve().parents[1]), root=tmp_path)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    try:
        assert proc.stdout.readline().strip() == "ready"
        cfg = _cfg(tmp_path)
        client = MlflowClient(str(cfg.mlflow.tracking_uri))
        exp = client.get_experiment_by_name(cfg.mlflow.experiment_name)
        running = client.search_runs([exp.experiment_id])
        assert {r.info.status for r in running} == {"RUNNING"} and len(running) == 2
        with Tracker(cfg).job():  # the holder is alive: nothing is ended
            pass
        assert all(client.get_run(r.info.run_id).info.status == "RUNNING" for r in running)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with Tracker(cfg).job():
        pass
    for r in running:
        run = client.get_run(r.info.run_id)
        assert run.info.status == "KILLED"
        assert f"process {proc.pid}" in run.data.tags["end_reason"]


def test_sweep_status_is_its_worst_job() -> None:
    from ipr_exp.tracking import worst_status

    assert worst_status(["FINISHED", "KILLED", "FINISHED"]) == "KILLED"
    assert worst_status(["KILLED", "FAILED"]) == "FAILED"
    assert worst_status(["FINISHED", "RUNNING"]) == "FAILED"
    assert worst_status([]) == "FINISHED"


def test_an_aborted_sweep_ends_with_its_worst_job(tmp_path: Path) -> None:
    """A sweep whose process died after a job failed is ended FAILED, not KILLED."""
    import socket
    import subprocess
    import sys

    from ipr_exp.tracking import end_orphaned_runs, ensure_experiment

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    exp = ensure_experiment(uri, "ipr-exp")
    client = MlflowClient(uri)
    owner = {"host": socket.gethostname(), "pid": dead}
    sweep = client.create_run(exp, tags={"run_kind": "sweep", **owner})
    job = client.create_run(exp, tags={"mlflow.parentRunId": sweep.info.run_id, **owner})
    client.set_terminated(job.info.run_id, status="FAILED")
    assert end_orphaned_runs(client, exp) == [sweep.info.run_id]
    assert client.get_run(sweep.info.run_id).info.status == "FAILED"


def _create(args: tuple[str, str]) -> str:
    from ipr_exp.tracking import ensure_experiment

    return ensure_experiment(args[0], "ipr-exp", args[1])


def test_two_jobs_creating_a_new_store_at_once_both_succeed(tmp_path: Path) -> None:
    """Issue 13 item 2: one of two jobs on a new mlflow.db died on 'table ... exists'."""
    import multiprocessing as mp

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with mp.get_context("spawn").Pool(2) as pool:
        ids = pool.map(_create, [(uri, str(tmp_path / "art"))] * 2)
    assert ids[0] == ids[1]
