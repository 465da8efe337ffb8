"""The chain of stages: simulate -> perceive -> label -> train -> evaluate -> report.

``simulate`` and ``report`` are shared by every experiment. The middle stages
belong to the paper's parts (``ivoa``, ``stereo_uncertainty``, ``ivslam``); each
part registers its stage functions in ``ipr_exp.experiments.<part>.STAGES``. A
stage a part has not implemented yet is recorded as such in
``pipeline_status.json`` (and shown in REPORT.md) instead of being faked.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import logging
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.config import STAGE_ORDER
from ipr_exp.data.errors import DataError
from ipr_exp.report.provenance import (
    Stamp,
    config_hash,
    now,
    snapshot,
    stamp_files,
    written_since,
)
from ipr_exp.safe_files import load_npz
from ipr_exp.tracking import Tracker, data_hash, git_info

log = logging.getLogger(__name__)

SHARED_STAGES = ("simulate", "report")
STATUS_FILE = "pipeline_status.json"


@dataclass
class StageContext:
    """What a stage function gets: the resolved config, where to write, and the tracker."""

    cfg: DictConfig
    tracker: Tracker
    results_dir: Path
    work_dir: Path
    data_root: Path
    part: str | None = None
    #: the work dir of the run whose trained parts this run applies (``paths.trained_dir``)
    trained_dir: Path | None = None

    def part_work_dir(self) -> Path:
        path = self.work_dir / (self.part or "shared")
        path.mkdir(parents=True, exist_ok=True)
        return path

    def trained_part_dir(self) -> Path:
        """Where the part's trained state is read: this run's part work dir, or, when it
        applies another run's trained parts (``paths.trained_dir``), that run's."""
        if self.trained_dir is None:
            return self.part_work_dir()
        return self.trained_dir / (self.part or "shared")

    def checkpoint_dir(self, kind: str = "checkpoints", member: int | None = None) -> Path:
        """Where a learned part keeps its checkpoints: ``<part work dir>/<kind>`` (the
        trained run's, see :meth:`trained_part_dir`), one ``member<k>`` folder per member
        of an ensemble. Not created: a stage that only reads checkpoints must not leave
        empty folders behind."""
        path = self.trained_part_dir() / kind
        return path if member is None else path / f"member{member}"

    def require(self, path: Path, stage: str) -> Path:
        """``path``, or a :class:`DataError` naming the earlier stage that writes it, so
        a stage rerun alone says what to run instead of failing deep inside numpy."""
        if not path.exists():
            raise DataError(f"{path.name}: missing output of the '{stage}' stage; run it "
                            f"first ({path})")
        return path

    def load_npz(self, relpath: str | Path, stage: str) -> dict[str, np.ndarray]:
        """Every array of an earlier stage's ``.npz`` (``relpath`` is under the part's work
        dir), read at once so the file is closed before the stage goes on."""
        path = self.part_work_dir() / relpath
        if not path.exists():
            raise FileNotFoundError(f"{path}: not found; run the {stage} stage first")
        return load_npz(path, f"{stage} output")


StageFn = Callable[[StageContext], None]


def shared_stage(name: str) -> StageFn:
    module = importlib.import_module(f"ipr_exp.stages.{name}")
    return module.run


def part_stages(part: str) -> dict[str, StageFn]:
    """Stage functions a part implements (empty until its module exists)."""
    name = f"ipr_exp.experiments.{part}"
    if importlib.util.find_spec(name) is None:
        return {}
    return dict(getattr(importlib.import_module(name), "STAGES", {}))


def ordered_stages(stages: list[str]) -> list[str]:
    """Stages in pipeline order; duplicates dropped (the schema already rejected unknowns)."""
    wanted = {str(s) for s in stages}
    return [s for s in STAGE_ORDER if s in wanted]


def _update_status(results_dir: Path, stage: str, part: str, state: str, seconds: float) -> None:
    path = results_dir / STATUS_FILE
    status = json.loads(path.read_text()) if path.exists() else {}
    status.setdefault(stage, {})[part] = {"state": state, "seconds": round(seconds, 2)}
    atomic_write_text(path, json.dumps(status, indent=2, sort_keys=True))


def _update_metrics(results_dir: Path, part: str, stage: str,
                    metrics: dict[str, float]) -> None:
    """``<part>_metrics.json``: every metric a part's stages logged, for DVC and diffs."""
    path = results_dir / f"{part}_metrics.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[stage] = {k: v for k, v in sorted(metrics.items()) if v == v}  # NaN is not JSON
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


class _Provenance:
    """Stamps what each stage wrote (``provenance.json``); the data hash is taken once
    per job, again after ``simulate`` (which may have written the data)."""

    def __init__(self, cfg: DictConfig, tracker: Tracker) -> None:
        self.cfg, self.tracker = cfg, tracker
        self.commit, self.dirty = git_info(Path(cfg.paths.root))
        self._data_hash: str | None = None

    def stamp(self, results_dir: Path, stage: str, part: str | None,
              before: dict[str, tuple[int, int]]) -> None:
        files = written_since(results_dir, before)
        if self._data_hash is None or stage == "simulate":
            self._data_hash = data_hash(Path(self.cfg.dataset.root))
        stamp = Stamp(stage=stage if part is None else f"{part}/{stage}",
                      dataset=str(self.cfg.dataset.name), data_root=str(self.cfg.dataset.root),
                      data_hash=self._data_hash, config_hash=config_hash(self.cfg, part),
                      git_commit=self.commit, git_dirty=self.dirty,
                      mlflow_run=self.tracker.job_run_id or "", written=now())
        stamp_files(results_dir, files, stamp)
        self.tracker.set_tag("config_hash", stamp.config_hash, job_level=False)


def torch_threads(cfg: DictConfig, environ: Mapping[str, str] = os.environ) -> int:
    """torch's intra-op threads for a part's stage (0: torch's default): the one setting
    ``trainer.num_threads``, capped by ``OMP_NUM_THREADS`` where that is set. A parallel
    sweep's workers get ``OMP_NUM_THREADS`` = cores / jobs from joblib (``hydra/launcher=
    local``); an explicit ``torch.set_num_threads(2)`` in each of two jobs on 2 cores
    oversubscribed them, and OpenMP's spinning threads then made a training epoch ~10x
    slower than the two jobs run one after the other (BENCHMARKS.md, 2026-12-24)."""
    threads = int((cfg.get("trainer") or {}).get("num_threads", 0))
    cap = environ.get("OMP_NUM_THREADS", "")
    if cap.isdigit() and int(cap) > 0:
        threads = min(threads, int(cap)) if threads > 0 else int(cap)
    return threads


def _set_torch_threads(cfg: DictConfig) -> None:
    """Only part stages import torch; rendering does not need it."""
    threads = torch_threads(cfg)
    if threads > 0:
        import torch

        torch.set_num_threads(threads)


def run_pipeline(cfg: DictConfig, tracker: Tracker) -> dict[str, dict[str, str]]:
    """Run the configured stages in order; return {stage: {part: state}}."""
    results_dir = Path(cfg.paths.results_dir)
    work_dir = Path(cfg.paths.work_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    work_dir.mkdir(parents=True, exist_ok=True)
    parts = [str(p) for p in cfg.experiment.parts]
    summary: dict[str, dict[str, str]] = {}
    provenance = _Provenance(cfg, tracker)
    trained = cfg.paths.get("trained_dir")
    trained_dir = Path(str(trained)) if trained else None
    if trained_dir is not None:
        tracker.set_tag("trained_dir", str(trained_dir))
        log.info("applying the trained parts of %s (nothing is fitted)", trained_dir)
    for stage in ordered_stages(list(cfg.stages)):
        jobs = [(None, shared_stage(stage))] if stage in SHARED_STAGES else [
            (part, part_stages(part).get(stage)) for part in parts
        ]
        for part, fn in jobs:
            key = part or "shared"
            if fn is None:
                log.warning("%s: stage '%s' is not implemented yet; skipped", part, stage)
                _update_status(results_dir, stage, key, "not implemented", 0.0)
                summary.setdefault(stage, {})[key] = "not implemented"
                continue
            ctx = StageContext(cfg, tracker, results_dir, work_dir,
                               Path(cfg.dataset.root), part=part, trained_dir=trained_dir)
            if part is not None:
                _set_torch_threads(cfg)
            run_name = stage if part is None else f"{part}/{stage}"
            start = time.perf_counter()
            before = snapshot(results_dir)
            log.info("stage %s", run_name)
            _update_status(results_dir, stage, key, "running", 0.0)
            try:
                with tracker.stage(run_name):
                    fn(ctx)
                    if part is not None:
                        _update_metrics(results_dir, part, stage, tracker.stage_metrics)
                    if stage != "report":
                        provenance.stamp(results_dir, stage, part, before)
            except BaseException:
                _update_status(results_dir, stage, key, "failed", time.perf_counter() - start)
                raise
            _update_status(results_dir, stage, key, "done", time.perf_counter() - start)
            summary.setdefault(stage, {})[key] = "done"
    return summary
