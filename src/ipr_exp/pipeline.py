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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig

from ipr_exp.config import STAGE_ORDER
from ipr_exp.tracking import Tracker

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

    def part_work_dir(self) -> Path:
        path = self.work_dir / (self.part or "shared")
        path.mkdir(parents=True, exist_ok=True)
        return path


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


def _write_atomic(path: Path, text: str) -> None:
    """Readers (the report, a second terminal) never see a half-written file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _update_status(results_dir: Path, stage: str, part: str, state: str, seconds: float) -> None:
    path = results_dir / STATUS_FILE
    status = json.loads(path.read_text()) if path.exists() else {}
    status.setdefault(stage, {})[part] = {"state": state, "seconds": round(seconds, 2)}
    _write_atomic(path, json.dumps(status, indent=2, sort_keys=True))


def _update_metrics(results_dir: Path, part: str, stage: str,
                    metrics: dict[str, float]) -> None:
    """``<part>_metrics.json``: every metric a part's stages logged, for DVC and diffs."""
    path = results_dir / f"{part}_metrics.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[stage] = {k: v for k, v in sorted(metrics.items()) if v == v}  # NaN is not JSON
    _write_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def run_pipeline(cfg: DictConfig, tracker: Tracker) -> dict[str, dict[str, str]]:
    """Run the configured stages in order; return {stage: {part: state}}."""
    results_dir = Path(cfg.paths.results_dir)
    work_dir = Path(cfg.paths.work_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    work_dir.mkdir(parents=True, exist_ok=True)
    parts = [str(p) for p in cfg.experiment.parts]
    summary: dict[str, dict[str, str]] = {}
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
                               Path(cfg.dataset.root), part=part)
            run_name = stage if part is None else f"{part}/{stage}"
            start = time.perf_counter()
            log.info("stage %s", run_name)
            _update_status(results_dir, stage, key, "running", 0.0)
            try:
                with tracker.stage(run_name):
                    fn(ctx)
            except BaseException:
                _update_status(results_dir, stage, key, "failed", time.perf_counter() - start)
                raise
            _update_status(results_dir, stage, key, "done", time.perf_counter() - start)
            if part is not None:
                _update_metrics(results_dir, part, stage, tracker.stage_metrics)
            summary.setdefault(stage, {})[key] = "done"
    return summary
