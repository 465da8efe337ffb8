"""Benchmark: the learned stereo net F's training steps and inference at a profile's size.

Times what decides the default run's budget: one optimiser step of ``StereoNetModule``'s
loss (deep supervision, photometric jitter, AdamW) on the profile's crops and batch, and
one inference pass on a whole frame, with torch's intra-op threads fixed.

    .venv/bin/python bench/stereo_net_speed.py --profile default --threads 2
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from helpers import compose_cfg  # noqa: E402

from ipr_exp.components import component_kwargs  # noqa: E402
from ipr_exp.training.stereo_module import StereoNetModule  # noqa: E402

SIZES = {"fast": (120, 160), "default": (240, 320), "paper": (480, 640)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", choices=sorted(SIZES))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    part = compose_cfg(["experiment=stereo_uncertainty", f"profile={args.profile}"]
                       ).stereo_uncertainty
    sched = part.schedule
    ch, cw = sched.get("stereo_crop") or (sched.crop_height, sched.crop_width)
    bs = int(sched.stereo_batch_size)
    torch.manual_seed(0)
    module = StereoNetModule(component_kwargs(part.perception),
                             architecture=str(part.perception._target_), lr=float(sched.stereo_lr))
    opt = torch.optim.AdamW(module.parameters(), lr=float(sched.stereo_lr))
    batch = {"left": torch.rand(bs, 3, ch, cw) - 0.5, "right": torch.rand(bs, 3, ch, cw) - 0.5,
             "disparity": torch.rand(bs, ch, cw) * (module.net.max_disp - 2)}
    module.log = lambda *a, **k: None  # type: ignore[method-assign]  # no trainer here
    times = []
    for i in range(args.steps + 3):
        t0 = time.perf_counter()
        loss = module.training_step(batch, i)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i >= 3:
            times.append(time.perf_counter() - t0)
    h, w = SIZES[args.profile]
    frame = torch.rand(1, 3, h, w) - 0.5
    module.net.eval()
    inf = []
    with torch.no_grad():
        for i in range(8):
            t0 = time.perf_counter()
            module.net(frame, frame)
            if i >= 2:
                inf.append(time.perf_counter() - t0)
    step = statistics.median(times)
    print(f"profile={args.profile} threads={args.threads} crop={ch}x{cw} batch={bs} "
          f"params={sum(p.numel() for p in module.parameters())}")
    print(f"train step: {1000 * step:.0f} ms median ({1 / step:.2f} steps/s); "
          f"{int(sched.get('stereo_steps_per_epoch', 0)) or '-'} steps/epoch")
    print(f"inference {w}x{h}: {1000 * statistics.median(inf):.0f} ms median")


if __name__ == "__main__":
    main()
