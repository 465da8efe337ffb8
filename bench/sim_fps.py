"""Stereo frames per second of the simulator with every effect on (2 workers by default).

Generates into a temporary folder and prints a small table. Usage:
    python bench/sim_fps.py [--workers 2] [--frames 40] [--sizes 320x240 640x480]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import ipr_exp.sim  # noqa: F401  (sets MUJOCO_GL / LP_NUM_THREADS defaults)
from ipr_exp.sim.config import SimConfig
from ipr_exp.sim.generator import generate_dataset


def bench(width: int, height: int, workers: int, frames: int, sessions: int) -> tuple[float, float]:
    """(frames/s including worker start-up, total seconds) for one image size."""
    n_city = (sessions + 1) // 2
    cfg = SimConfig(width=width, height=height, frames_per_session=frames, workers=workers,
                    sessions={"city": n_city, "neighborhood": sessions - n_city})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate_dataset(cfg, Path(tmp), seed=0, progress=False)
        dt = time.perf_counter() - t0
    return sessions * frames / dt, dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--frames", type=int, default=40, help="frames per session")
    ap.add_argument("--sessions", type=int, default=4)
    ap.add_argument("--sizes", nargs="+", default=["320x240", "640x480"])
    args = ap.parse_args()
    rows = []
    for s in args.sizes:
        w, h = (int(v) for v in s.split("x"))
        fps, dt = bench(w, h, args.workers, args.frames, args.sessions)
        rows.append((s, args.workers, args.sessions * args.frames, dt, fps))
    print(f"{'size':>9} {'workers':>7} {'frames':>6} {'seconds':>8} {'stereo fps':>10}")
    for s, wk, n, dt, fps in rows:
        print(f"{s:>9} {wk:>7d} {n:>6d} {dt:>8.1f} {fps:>10.2f}")


if __name__ == "__main__":
    main()
