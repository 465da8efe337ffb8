"""Tracking rate of the stereo SLAM (plain ORB-SLAM mode) on the ray-cast street.

Usage: .venv/bin/python bench/slam_fps.py [--width 640 --height 480 --frames 60]
Rendering is done before timing; only ``StereoSlam.process`` is timed. Then the IV-SLAM
path runs with a fixed, spatially varying cost map (so the net's own time is excluded) to
measure what per-feature thresholds add. ``--solvers`` also times the GTSAM form of the
motion-only rounds (the same error; see ``perception/vslam/pose_solver.py``).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ipr_exp.data.street_scene import street_frames
from ipr_exp.perception.vslam import SlamSettings, StereoSlam


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--solvers", default="vectorised",
                    help="comma-separated motion-only solvers to time (vectorised,gtsam)")
    args = ap.parse_args()
    frames, calib = street_frames(args.frames, args.width, args.height, seed=0)
    print(f"load {os.getloadavg()[0]:.2f}; {args.width}x{args.height}, {args.frames} frames")
    yy, xx = np.mgrid[0:args.height, 0:args.width]
    cmap = (0.5 + 0.5 * np.sin(xx / 37.0) * np.cos(yy / 23.0)).astype(np.float32)
    runs = [(solver, name, cost_fn) for solver in args.solvers.split(",")
            for name, cost_fn in (("ORB-SLAM", None), ("IV-SLAM (fixed varying cost map)",
                                                       lambda img: cmap))]
    for solver, name, cost_fn in runs:
        best = np.inf
        for _ in range(args.repeats):
            slam = StereoSlam(SlamSettings(motion_only_solver=solver), calib, cost_fn)
            t0 = time.perf_counter()
            for f in frames:
                slam.process(f.index, f.timestamp, f.left, f.right)
            best = min(best, time.perf_counter() - t0)
        kfs = sum(fl.keyframe for fl in slam.logs)
        slam.finish()
        end = slam.subtrajectories[-1].poses[-1][:3, 3] if slam.subtrajectories else None
        ms = 1e3 * best / args.frames
        print(f"[{solver}] {name}: {args.frames / best:.1f} frames/s ({ms:.1f} ms/frame), "
              f"failures {len(slam.failures)}, keyframes {kfs}, end position {end}")


if __name__ == "__main__":
    main()
