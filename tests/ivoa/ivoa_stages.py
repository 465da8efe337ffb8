"""The IVOA stage functions called directly on a tiny ray-cast dataset (no CLI, no MLflow)."""

from __future__ import annotations

from pathlib import Path

from helpers import compose_cfg
from ivoa_synth import write_dataset

from ipr_exp.pipeline import StageContext
from ipr_exp.tracking import Tracker


def stage_context(root: Path, overrides: list[str] | None = None) -> StageContext:
    """A context for part ``ivoa`` on ``root/data`` (written on first use), as the pipeline
    makes it; ``overrides`` are Hydra overrides on top of a one-epoch fast profile."""
    data = root / "data"
    if not data.exists():
        write_dataset(data, n=3, w=96, h=72)
    cfg = compose_cfg(["experiment=ivoa", "profile=fast", f"paths.root={root}",
                       "dataset=custom", f"dataset.root={data}",
                       "dataset.train=[city/s000,city/s001]", "dataset.id_test=[city/s002]",
                       "dataset.ood_test=[neighborhood/*]", "mlflow.enabled=false",
                       "ivoa.introspection.epochs=1",
                       "ivoa.introspection.samples_per_epoch=128", *(overrides or [])])
    return StageContext(cfg, Tracker(cfg), root / "results", root / "work", data, part="ivoa")
