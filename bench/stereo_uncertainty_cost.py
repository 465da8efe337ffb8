"""Benchmark: compute cost of IPr vs Ensemble vs MC-Dropout, side by side in one run.

Timing and memory do not depend on the weights, so by default the nets are freshly
initialised with the architecture of a profile (``--profile``); ``--work-dir`` uses the
trained checkpoints of a pipeline run instead. Writes compute_cost.csv/.md/.png.

    .venv/bin/python bench/stereo_uncertainty_cost.py --profile default --out /tmp/cost
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from helpers import compose_cfg  # noqa: E402

from ipr_exp.evaluation.compute_cost import COLUMNS, ComputeCost, cost_figure  # noqa: E402
from ipr_exp.experiments.stereo_uncertainty import _kwargs  # noqa: E402
from ipr_exp.introspection.pixel_net import PixelNetModule  # noqa: E402
from ipr_exp.report.tables import to_markdown, write_table  # noqa: E402
from ipr_exp.training.stereo_module import StereoNetModule  # noqa: E402

SIZES = {"fast": (120, 160), "default": (240, 320), "paper": (480, 640)}


def _save(module: torch.nn.Module, path: Path) -> str:
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)},
               path)
    return str(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", choices=sorted(SIZES))
    ap.add_argument("--work-dir", type=Path, default=None,
                    help="intermediate/<profile>/stereo_uncertainty of a pipeline run")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--sequential", dest="parallel", action="store_false",
                    help="run the baselines' samples / members one after another")
    ap.add_argument("--out", type=Path, default=Path("bench_results/stereo_uncertainty"))
    args = ap.parse_args()
    cfg = compose_cfg(["experiment=stereo_uncertainty", f"profile={args.profile}"])
    part = cfg.stereo_uncertainty
    members = int(part.ensemble.members)
    h, w = SIZES[args.profile]
    fxb = (h / 2) / 0.5773502691896258 * 0.5  # fy = (H/2)/tan(30 deg), baseline 0.5 m
    with tempfile.TemporaryDirectory() as tmp:
        if args.work_dir:
            stereo = [str(args.work_dir / "stereo_net" / f"member{m}" / "last.ckpt")
                      for m in range(members)]
            pixel = str(args.work_dir / "pixel_net" / "member0" / "last.ckpt")
        else:
            stereo = []
            for m in range(members):
                torch.manual_seed(m)
                stereo.append(_save(StereoNetModule(_kwargs(part.perception)),
                                    Path(tmp) / f"s{m}.ckpt"))
            pixel = _save(PixelNetModule(_kwargs(part.introspection)), Path(tmp) / "p.ckpt")
        cost = ComputeCost(runs=args.runs, threads=args.threads, device=args.device)
        rows = cost.measure(stereo, pixel, int(part.mc_dropout.samples), h, w, fxb,
                            args.parallel, args.parallel)
    df = pd.DataFrame(rows)[COLUMNS]
    write_table(df, args.out, "compute_cost")
    cost_figure(rows, str(args.out / "compute_cost.png"))
    print(f"profile={args.profile} image={w}x{h} parallel={args.parallel}")
    print(to_markdown(df, ".2f"))


if __name__ == "__main__":
    main()
