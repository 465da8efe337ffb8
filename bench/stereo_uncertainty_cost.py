"""Benchmark: compute cost of every method of the learned-stereo experiment, side by side.

Timing and memory do not depend on the weights, so by default the nets are freshly
initialised with the architecture of a profile (``--profile``) and laid out as a pipeline
run lays them out; ``--work-dir`` uses the trained checkpoints of a pipeline run instead.
The methods are the profile's ``stereo_uncertainty.methods``, each timed through its own
cost recipe, as the evaluate stage does. Writes compute_cost.csv/.md/.png.

    .venv/bin/python bench/stereo_uncertainty_cost.py --profile default --out /tmp/cost
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import pandas as pd
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from helpers import compose_cfg  # noqa: E402

from ipr_exp.baselines.kg_variance import KGModule  # noqa: E402
from ipr_exp.components import component_kwargs  # noqa: E402
from ipr_exp.evaluation.compute_cost import (  # noqa: E402
    COLUMNS,
    ComputeCost,
    perception_recipe,
)
from ipr_exp.experiments.stereo_uncertainty import build_methods  # noqa: E402
from ipr_exp.introspection.pixel_net import PixelNetModule  # noqa: E402
from ipr_exp.methods.base import MethodStage  # noqa: E402
from ipr_exp.pipeline import StageContext  # noqa: E402
from ipr_exp.report.stereo_figures import cost_figure  # noqa: E402
from ipr_exp.report.tables import to_markdown, write_table  # noqa: E402
from ipr_exp.training.stereo_module import StereoNetModule  # noqa: E402

SIZES = {"fast": (120, 160), "default": (240, 320), "paper": (480, 640)}


def _save(module: torch.nn.Module, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)},
               path)
    return str(path)


def _fresh_work_dir(part, work: Path) -> None:  # noqa: ANN001
    """Freshly initialised nets where a pipeline run leaves its checkpoints."""
    net = component_kwargs(part.perception)
    arch = str(part.perception._target_)
    for m in range(int(part.stereo_members)):
        torch.manual_seed(m)
        _save(StereoNetModule(net, architecture=arch),
              work / "stereo_net" / f"member{m}" / "last.ckpt")
    for k in range(int(part.schedule.introspection_members)):
        _save(PixelNetModule(component_kwargs(part.introspection),
                             architecture=str(part.introspection._target_)),
              work / "pixel_net" / f"member{k}" / "last.ckpt")
    kg = part.get("kg")
    if kg is not None:
        _save(KGModule({"base_kwargs": net, "base_architecture": arch,
                        "head_channels": int(kg.head_channels),
                        "max_log_sigma": float(kg.max_log_sigma)}), work / "kg" / "last.ckpt")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", choices=sorted(SIZES))
    ap.add_argument("--work-dir", type=Path, default=None,
                    help="intermediate/<profile>/stereo_uncertainty of a pipeline run")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--out", type=Path, default=Path("bench_results/stereo_uncertainty"))
    args = ap.parse_args()
    # each sampling baseline is timed batched and one after another, and measured in the
    # faster form (the table's `form` column)
    cfg = compose_cfg(["experiment=stereo_uncertainty", f"profile={args.profile}"])
    part = cfg.stereo_uncertainty
    h, w = SIZES[args.profile]
    fxb = (h / 2) / 0.5773502691896258 * 0.5  # fy = (H/2)/tan(30 deg), baseline 0.5 m
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work_dir or Path(tmp) / "stereo_uncertainty"
        if not args.work_dir:
            _fresh_work_dir(part, work)
        # the part's work folder is <work_dir>/stereo_uncertainty, as in a pipeline run
        ctx = StageContext(cfg, None, Path(tmp), work.parent, Path(tmp), work.name)
        stage = MethodStage(ctx, part)
        cost = ComputeCost(runs=args.runs, threads=args.threads, device=args.device)
        rows = cost.measure([(m.name, m.cost_recipe(stage)) for m in build_methods(part)],
                            perception_recipe(str(stage.stereo_files()[0])), h, w, fxb)
    df = pd.DataFrame(rows)[COLUMNS]
    write_table(df, args.out, "compute_cost")
    cost_figure(rows, str(args.out / "compute_cost.png"))
    print(f"profile={args.profile} image={w}x{h} load {os.getloadavg()[0]:.2f}")
    print(to_markdown(df, ".2f"))


if __name__ == "__main__":
    main()
