"""MLflow: the one module that knows about runs, tags and artifacts.

Layout of runs: one *job run* per ``ipr-exp`` invocation (named
``<experiment>/<profile>``) holding the full resolved config as params and the
provenance tags, and one nested *stage run* per stage (``simulate``,
``ivoa/train``, ...) holding that stage's metrics and artifacts. A Hydra multirun
adds a *sweep run* above the job runs (``mlflow.parentRunId``), created once by
:class:`MlflowSweepCallback` before any job starts, which is also when the SQLite
schema is created, so parallel jobs never race on creating it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import socket
import subprocess
from collections.abc import Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import Any

import mlflow
from hydra.experimental.callback import Callback
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

PARENT_RUN_FILE = "mlflow_parent_run_id"
_MAX_PARAM_LEN = 6000
#: Tags naming the process that owns a run, so a later job can tell it is gone.
HOST_TAG, PID_TAG, END_REASON_TAG = "host", "pid", "end_reason"
#: Worst first: what a sweep run ends with when its jobs ended differently.
_STATUS_ORDER = ("FAILED", "KILLED", "FINISHED")


def owner_tags() -> dict[str, str]:
    """This process, as the tags of the runs it opens."""
    return {HOST_TAG: socket.gethostname(), PID_TAG: str(os.getpid())}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def end_orphaned_runs(client: MlflowClient, experiment_id: str) -> list[str]:
    """Mark KILLED every RUNNING run whose owning process on this host is gone.

    A job killed with SIGKILL (or a machine that lost power) cannot end its own runs; the
    next job on the same store does, with an ``end_reason`` tag. Runs of other hosts, of
    live processes and without owner tags are left alone.
    """
    host = socket.gethostname()
    ended = []
    runs = client.search_runs([experiment_id], filter_string="attributes.status = 'RUNNING'",
                              max_results=5000)
    # Sweep runs last: they end with the worst status of their (by then ended) jobs.
    for run in sorted(runs, key=lambda r: r.data.tags.get("run_kind") == "sweep"):
        tags = run.data.tags
        pid = tags.get(PID_TAG, "")
        if tags.get(HOST_TAG) != host or not pid.isdigit() or _alive(int(pid)):
            continue
        status = "KILLED"
        if tags.get("run_kind") == "sweep":
            jobs = client.search_runs(
                [experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{run.info.run_id}'")
            status = worst_status([status] + [j.info.status for j in jobs])
        client.set_tag(run.info.run_id, END_REASON_TAG,
                       f"process {pid} on {host} was gone when a later job started")
        client.set_terminated(run.info.run_id, status=status)
        ended.append(run.info.run_id)
    if ended:
        log.warning("MLflow: marked %d run(s) of killed jobs KILLED", len(ended))
    return ended


def worst_status(statuses: list[str]) -> str:
    """FAILED over KILLED over FINISHED; a job still RUNNING when its sweep ends failed."""
    ended = [s if s in _STATUS_ORDER else "FAILED" for s in statuses]
    return min(ended, key=_STATUS_ORDER.index) if ended else "FINISHED"


def _store_lock(tracking_uri: str) -> AbstractContextManager[object]:
    """A lock beside a SQLite store: two jobs creating a new store at once would both run
    its schema migration, and one died on 'table ... already exists'."""
    if not tracking_uri.startswith("sqlite:///"):
        return nullcontext()
    from filelock import FileLock

    db = Path(tracking_uri[len("sqlite:///"):])
    db.parent.mkdir(parents=True, exist_ok=True)
    return FileLock(str(db) + ".lock")


def ensure_experiment(tracking_uri: str, experiment_name: str,
                      artifact_location: str | None = None) -> str:
    """Create the store (schema) and the experiment if needed; return the experiment id."""
    with _store_lock(tracking_uri):
        return _ensure_experiment(tracking_uri, experiment_name, artifact_location)


def _ensure_experiment(tracking_uri: str, experiment_name: str,
                       artifact_location: str | None) -> str:
    client = MlflowClient(tracking_uri)
    exp = client.get_experiment_by_name(experiment_name)
    if exp is not None:
        return exp.experiment_id
    try:
        location = Path(artifact_location).resolve().as_uri() if artifact_location else None
        return client.create_experiment(experiment_name, artifact_location=location)
    except mlflow.exceptions.MlflowException:  # created meanwhile by another process
        exp = client.get_experiment_by_name(experiment_name)
        if exp is None:
            raise
        return exp.experiment_id


def flatten_config(cfg: Mapping[str, Any] | DictConfig, prefix: str = "") -> dict[str, str]:
    """Flatten a nested config into MLflow params (``a.b.c`` keys, string values)."""
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    out: dict[str, str] = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(flatten_config(value, prefix=f"{name}."))
        else:
            text = json.dumps(value) if isinstance(value, list | dict) else str(value)
            out[name] = text[:_MAX_PARAM_LEN]
    return out


def git_info(root: Path) -> tuple[str, str]:
    """Return (commit, dirty flag) of the code that runs, or 'unknown' outside git."""
    src = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=src, capture_output=True, text=True, check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown", "unknown"
    return commit, str(bool(status)).lower()


#: bytes read from the start of every image or array file by :func:`data_hash`
HEAD_BYTES = 4096
#: every SAMPLE_EVERY-th such file (in sorted order) is hashed whole
SAMPLE_EVERY = 50


def data_hash(root: Path) -> str:
    """A content fingerprint of a dataset folder, cheap enough for paper-scale data.

    Hashes every file's relative path and size, the full content of the text files (meta,
    calib, poses, times), the first HEAD_BYTES of every other file (a PNG's header and
    first compressed rows), and the whole of every SAMPLE_EVERY-th other file in sorted
    order. So a re-render, a replaced frame, or edited poses change it; an edit deep inside
    one frame that keeps its size may not, unless that frame is in the sample. Reading
    every byte would cost minutes on paper-scale data.
    """
    h = hashlib.sha256()
    if not root.exists():
        return "missing"
    k = 0
    for path in sorted(p for p in root.rglob("*") if p.is_file() and not _in_flight(p)):
        rel = path.relative_to(root).as_posix()
        try:
            size = path.stat().st_size
            if path.suffix in {".json", ".txt"}:
                content = path.read_bytes()
            else:
                with path.open("rb") as fh:
                    content = fh.read() if k % SAMPLE_EVERY == 0 else fh.read(HEAD_BYTES)
        except FileNotFoundError:  # replaced or removed by a job writing beside this one
            continue
        h.update(f"{rel}\0{size}\0".encode())
        h.update(content)
        if path.suffix not in {".json", ".txt"}:
            k += 1
    return h.hexdigest()[:16]


def _in_flight(path: Path) -> bool:
    """A file another job is writing (``atomic_io``'s ``.<name>.<token>.tmp``): a shard
    that finished first hashes the dataset while the other shards still render into it."""
    return path.name.startswith(".") and path.name.endswith(".tmp")


class Tracker:
    """Runs for one job: a job run with nested stage runs (no-op when disabled)."""

    def __init__(self, cfg: DictConfig) -> None:
        self.cfg = cfg
        self.enabled = bool(cfg.mlflow.enabled)
        self.uri = str(cfg.mlflow.tracking_uri)
        self.job_run_id: str | None = None
        #: metrics logged by the stage that runs now (also kept when MLflow is off)
        self.stage_metrics: dict[str, float] = {}

    @contextmanager
    def job(self, parent_run_id: str | None = None) -> Iterator[Tracker]:
        if not self.enabled:
            yield self
            return
        mlflow.set_tracking_uri(self.uri)
        exp_id = ensure_experiment(self.uri, self.cfg.mlflow.experiment_name,
                                   self.cfg.mlflow.artifact_location)
        mlflow.set_experiment(experiment_id=exp_id)
        end_orphaned_runs(MlflowClient(self.uri), exp_id)
        commit, dirty = git_info(Path(self.cfg.paths.root))
        tags = {
            **owner_tags(),
            "experiment": str(self.cfg.experiment.name),
            "profile": str(self.cfg.profile.name),
            "seed": str(self.cfg.seed),
            "git_commit": commit,
            "git_dirty": dirty,
            "run_kind": "job",
        }
        name = f"{self.cfg.experiment.name}/{self.cfg.profile.name}"
        with mlflow.start_run(
            experiment_id=exp_id, run_name=name, tags=tags, parent_run_id=parent_run_id
        ) as run:
            self.job_run_id = run.info.run_id
            mlflow.log_params(flatten_config(self.cfg))
            mlflow.log_text(OmegaConf.to_yaml(self.cfg, resolve=True), "config.yaml")
            yield self

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """A nested run for one stage; an exception marks it (and the job) FAILED."""
        self.stage_metrics = {}
        if not self.enabled:
            yield
            return
        with mlflow.start_run(run_name=name, nested=True,
                              tags={"stage": name, "run_kind": "stage", **owner_tags()}):
            yield

    def set_tag(self, key: str, value: str, job_level: bool = True) -> None:
        if not self.enabled:
            return
        mlflow.set_tag(key, value)
        if job_level and self.job_run_id is not None:
            MlflowClient(self.uri).set_tag(self.job_run_id, key, value)

    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        values = {k: float(v) for k, v in metrics.items()}
        self.stage_metrics.update(values)
        if self.enabled and values:
            mlflow.log_metrics(values)

    def log_artifact(self, path: Path, artifact_path: str | None = None) -> None:
        if self.enabled and path.exists():
            mlflow.log_artifact(str(path), artifact_path=artifact_path)


def lightning_logger(tracker: Tracker) -> Any:
    """A Lightning MLFlowLogger that writes into the active (stage) run, or False if off.

    Binding to the existing run keeps training curves inside the stage run instead of
    scattering them over separate top-level runs.
    """
    if not tracker.enabled or mlflow.active_run() is None:
        return False
    from lightning.pytorch.loggers import MLFlowLogger

    run = mlflow.active_run()
    return MLFlowLogger(tracking_uri=tracker.uri, run_id=run.info.run_id, log_model=False)


def parent_run_from_sweep(sweep_dir: str | os.PathLike[str] | None) -> str | None:
    """The sweep run's id, written by the callback into the sweep folder."""
    if not sweep_dir:
        return None
    path = Path(sweep_dir) / PARENT_RUN_FILE
    return path.read_text().strip() if path.exists() else None


class MlflowSweepCallback(Callback):
    """Creates the sweep's parent run before any job starts and closes it at the end."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if not config.mlflow.enabled:
            return
        uri = str(config.mlflow.tracking_uri)
        exp_id = ensure_experiment(uri, config.mlflow.experiment_name,
                                   config.mlflow.artifact_location)
        client = MlflowClient(uri)
        end_orphaned_runs(client, exp_id)
        sweep_dir = Path(config.hydra.sweep.dir)
        run = client.create_run(
            exp_id,
            run_name=f"sweep/{config.experiment.name}/{config.profile.name}",
            tags={"run_kind": "sweep", "profile": str(config.profile.name), **owner_tags(),
                  "sweep_dir": sweep_dir.name,
                  "overrides": json.dumps(list(config.hydra.overrides.task))},
        )
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / PARENT_RUN_FILE).write_text(run.info.run_id)
        log.info("MLflow sweep run %s", run.info.run_id)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        run_id = parent_run_from_sweep(config.hydra.sweep.dir)
        if not config.mlflow.enabled or run_id is None:
            return
        client = MlflowClient(str(config.mlflow.tracking_uri))
        run = client.get_run(run_id)
        children = client.search_runs(
            [run.info.experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{run_id}'"
        )
        client.set_terminated(run_id, status=worst_status([c.info.status for c in children]))
