"""Per-frame cost of the IVOA perception + introspection at 640x480 (issue 3 target < 100 ms).

SGBM (the configured `perception=sgbm`) on a synthetic textured stereo pair with the
paper-profile camera (fovy 60 deg, 0.5 m baseline), then the patch classifier
(`introspection=patch_classifier`, untrained weights: cost does not depend on them) on
every patch of the frame in one batch; with `perception_input` (the config's default) the
classifier's time includes turning SGBM's depth into its input planes (inverse depth,
validity, obstacle pixels). Usage:

    .venv/bin/python bench/ivoa_speed.py [--threads N] [--repeats R] [OVERRIDE ...]

OVERRIDEs are Hydra overrides of the config, e.g. `ivoa.introspection.perception_input=false`
for the image-only classifier.

SGBM (OpenCV's thread pool) and the classifier (torch's OpenMP threads) share the cores
one after the other; ``--omp-wait-policy PASSIVE`` stops torch's idle threads spinning into
SGBM's turn (set before torch is imported). On the 2-core VM the difference was within the
machine's noise (BENCHMARKS.md), so the default leaves OpenMP's own policy.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path


def _wait_policy() -> str:
    """OpenMP reads its wait policy once, when torch loads it: decide before the import."""
    for i, a in enumerate(sys.argv):
        if a == "--omp-wait-policy" and i + 1 < len(sys.argv):
            os.environ["OMP_WAIT_POLICY"] = sys.argv[i + 1]
    return os.environ.get("OMP_WAIT_POLICY") or "default"


WAIT_POLICY = _wait_policy()

import numpy as np  # noqa: E402
import torch  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402
from hydra.utils import instantiate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "ivoa"))
from ivoa_synth import Box, Scene, stereo  # noqa: E402

import ipr_exp.config  # noqa: E402,F401
from ipr_exp.data import StereoCalib  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--omp-wait-policy", default=WAIT_POLICY,
                    help="OpenMP wait policy of torch's threads (PASSIVE, ACTIVE)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the config")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import cv2

    cv2.setNumThreads(args.threads)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=ivoa", "profile=paper",
                                              *args.overrides])
    w, h = 640, 480
    scene = Scene(boxes=[Box(-1.5, 0.0, 5, 6, 1.2), Box(1.0, 2.5, 8, 9, 0.8)], seed=1)
    left, right, _, _, K = stereo(scene, w, h, baseline=0.5)
    calib = StereoCalib(K=K, baseline_m=0.5)
    sgbm = instantiate(cfg.ivoa.perception)
    det = instantiate(cfg.ivoa.obstacles)
    model = instantiate(cfg.ivoa.introspection)  # torch threads: set above
    model.module = model.new_module(0).eval()
    grid = det.patch_grid(w, h)
    t_sgbm, t_cls = [], []
    for k in range(args.repeats + 3):
        t0 = time.perf_counter()
        depth = sgbm(left, right, calib)
        t1 = time.perf_counter()
        model.predict_proba(*model.frame_inputs(left, grid, depth, K, det))
        t2 = time.perf_counter()
        if k >= 3:  # warm-up
            t_sgbm.append((t1 - t0) * 1000)
            t_cls.append((t2 - t1) * 1000)
    total = np.array(t_sgbm) + np.array(t_cls)
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} "
          f"torch threads, {len(grid)} patches of {grid.size}px, SGBM "
          f"{sgbm.range_for(calib, w)} disparities ({sgbm.mode}), classifier input "
          f"{model.channels} channels (perception_input={model.perception_input}), "
          f"OMP_WAIT_POLICY={WAIT_POLICY}")
    print(f"sgbm_ms median {np.median(t_sgbm):.1f}  classifier_ms median {np.median(t_cls):.1f}"
          f"  total_ms median {np.median(total):.1f} (min {total.min():.1f})")


if __name__ == "__main__":
    main()
