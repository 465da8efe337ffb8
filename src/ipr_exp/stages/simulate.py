"""Stage ``simulate``: render the simulated dataset, or ingest (validate) a user's own."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from omegaconf import OmegaConf

from ipr_exp.atomic_io import atomic_write_text
from ipr_exp.data.splits import resolve_splits
from ipr_exp.data.summary import dataset_metrics, dataset_summary
from ipr_exp.pipeline import StageContext
from ipr_exp.report.figures import dataset_samples
from ipr_exp.report.tables import write_table
from ipr_exp.tracking import data_hash

log = logging.getLogger(__name__)


def run(ctx: StageContext) -> None:
    cfg = ctx.cfg
    root = Path(cfg.dataset.root)
    if cfg.dataset.generate:
        from ipr_exp.sim.generator import generate_dataset  # MuJoCo only when rendering
        from ipr_exp.sim.presets import (
            render_calibration,
            render_easy_preset,
            render_testbed,
        )

        generate_dataset(OmegaConf.to_object(cfg.sim), root, seed=int(cfg.seed))
        render_easy_preset(cfg)
        render_testbed(cfg)
        render_calibration(cfg)
        if int(cfg.sim.num_shards) > 1:
            log.info("shard %d/%d written; summary left to a full run",
                     cfg.sim.shard, cfg.sim.num_shards)
            return
    splits = resolve_splits(cfg.dataset)
    summary = dataset_summary(splits)
    table = write_table(summary, ctx.results_dir, "dataset_summary", floatfmt=".3f")
    figure = dataset_samples([s for seqs in splits.values() for s in seqs],
                             ctx.results_dir / "dataset_samples.png")
    ctx.tracker.set_tag("data_hash", data_hash(root))
    metrics = dataset_metrics(summary)
    metrics_path = ctx.results_dir / "dataset_metrics.json"
    atomic_write_text(metrics_path, json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    ctx.tracker.log_metrics(metrics)
    for path in (table, table.with_suffix(".md"), figure, metrics_path):
        ctx.tracker.log_artifact(path)
