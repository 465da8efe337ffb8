"""The replicate sweep's last step: aggregate the seeds and give the numbers to MLflow.

``ipr-exp -m seed=0,1,2 replicates.enabled=true`` runs one job per seed (each with its own
results and intermediate folders); when the sweep ends, this aggregates the seeds its jobs
ran and logs the across-seed tables as the sweep's parent run's metrics and artifacts.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def sweep_seeds(sweep_dir: Path) -> list[int]:
    """The seeds of a sweep's jobs, from each job's saved config (``<job>/.hydra``)."""
    seeds = []
    for cfg in sorted(Path(sweep_dir).glob("*/.hydra/config.yaml")):
        seed = OmegaConf.load(cfg).get("seed")
        if seed is not None:
            seeds.append(int(seed))
    return sorted(set(seeds))


def metric_key(name: str) -> str:
    """An MLflow-safe metric name (letters, digits, _ - . / and spaces)."""
    return re.sub(r"[^\w\-./ ]", "_", name)[:250]


class ReplicatesCallback(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if not config.replicates.enabled:
            return
        from ipr_exp.replicates.aggregate import aggregate

        sweep_dir = Path(config.hydra.sweep.dir)
        seeds = sweep_seeds(sweep_dir)
        out_dir = Path(config.paths.replicates_dir)
        done = [s for s in seeds if (out_dir / f"seed{s}").is_dir()]
        if not done:
            log.warning("replicates: no job of the sweep wrote a results folder in %s",
                        out_dir)
            return
        if len(done) < len(seeds):
            log.warning("replicates: seeds %s wrote no results folder; aggregating %s",
                        sorted(set(seeds) - set(done)), done)
        tables = aggregate(out_dir, done, float(config.replicates.level))
        if config.mlflow.enabled:
            _log_to_parent(config, sweep_dir, out_dir, tables)


def _log_to_parent(config: DictConfig, sweep_dir: Path, out_dir: Path,
                   tables: dict[str, Any]) -> None:
    import math

    from mlflow import MlflowClient
    from mlflow.entities import Metric

    from ipr_exp.tracking import parent_run_from_sweep

    run_id = parent_run_from_sweep(sweep_dir)
    if run_id is None:
        return
    client = MlflowClient(str(config.mlflow.tracking_uri))
    metrics = []
    for stem in ("metrics", "paired"):
        for r in tables[stem].itertuples():
            for col in ("mean", "ci_low", "ci_high"):
                v = float(getattr(r, col))
                if math.isfinite(v):
                    metrics.append(Metric(metric_key(f"{stem}/{r.metric}/{col}"), v, 0, 0))
    for i, r in enumerate(tables["claims"].itertuples()):
        v = float(r.estimate)
        if math.isfinite(v):
            metrics.append(Metric(f"claim{i:02d}/estimate", v, 0, 0))
        client.set_tag(run_id, f"claim{i:02d}", f"{r.verdict}: {r.claim}"[:5000])
    for k in range(0, len(metrics), 900):  # MLflow's batch limit is 1000
        client.log_batch(run_id, metrics=metrics[k:k + 900])
    for p in sorted(out_dir.glob("*.csv")) + sorted(out_dir.glob("*.md")):
        client.log_artifact(run_id, str(p), "replicates")


__all__ = ["ReplicatesCallback", "metric_key", "sweep_seeds"]
