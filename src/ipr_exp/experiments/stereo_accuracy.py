"""Part ``stereo_accuracy``: how good is the stereo perception function itself?

Runs the configured stereo perception function (SGBM, or the learned net with
``perception@stereo_accuracy.perception=stereo_net_trained``) and, beside it, the
reference SGBM on every split of any dataset with ground truth, and writes
``stereo_accuracy.csv``, one row per method and image pair (pairs without ground truth,
such as a benchmark's test scenes beside its training scenes, are skipped and named in the
log; none with ground truth is an error):

- ``bad_1/2/4``: share of pixels with ground truth whose estimate is missing or off by
  more than 1 / 2 / 4 px (a missing estimate counts as bad: it is no help to a robot);
- ``mae_disp_px`` and ``mae_depth_m``: mean absolute disparity / depth error over pixels
  where both the estimate and the ground truth are valid;
- ``valid_frac``: share of ground-truth pixels that have an estimate.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import pandas as pd
from hydra.utils import instantiate
from omegaconf import OmegaConf

from ipr_exp.data.errors import DataError
from ipr_exp.data.sampling import frame_indices
from ipr_exp.data.splits import resolve_splits
from ipr_exp.evaluation.perception_accuracy import disparity_metrics, method_means
from ipr_exp.pipeline import StageContext
from ipr_exp.report.tables import write_table

log = logging.getLogger(__name__)

#: table names of the perception functions this part knows
METHOD_NAMES = {"SGBMDepth": "SGBM", "TrainedStereoNet": "GA-Net-like"}


def _methods(cfg: Any) -> dict[str, Any]:
    """The configured perception function, and the reference (SGBM) beside it unless
    they are the same."""
    part = cfg.stereo_accuracy
    main = instantiate(part.perception)
    out = {METHOD_NAMES.get(type(main).__name__, type(main).__name__): main}
    ref = part.get("reference")
    if ref is not None and ref.get("_target_") != part.perception.get("_target_"):
        r = instantiate(ref)
        out.setdefault(METHOD_NAMES.get(type(r).__name__, type(r).__name__), r)
    return out


def evaluate(ctx: StageContext) -> None:
    """``stereo_accuracy.csv``: every method on every kept image pair of every split, so
    the learned net and SGBM are compared on the very same pairs."""
    cfg = ctx.cfg
    methods = _methods(cfg)
    settings = OmegaConf.to_container(cfg.stereo_accuracy, resolve=True)
    max_frames = int(settings.get("max_frames_per_session", 0))  # type: ignore[union-attr]
    rows: list[dict] = []
    without_gt: list[str] = []
    for split, seqs in resolve_splits(cfg.dataset).items():
        for seq in seqs:
            if not seq.has_depth:
                # a benchmark's test scenes sit beside its training scenes (ETH3D, KITTI's
                # testing/): measured are the pairs with ground truth, the others are named
                without_gt.append(f"{seq.name} ({seq.path})")
                continue
            rows += _measure_sequence(seq, split, methods, max_frames)
    if without_gt:
        log.warning("stereo_accuracy: %d pair(s) without ground truth skipped: %s",
                    len(without_gt), ", ".join(without_gt))
    if not rows:
        if without_gt:
            raise DataError(f"stereo_accuracy: no pair has ground truth to measure against "
                            f"({', '.join(without_gt)})")
        raise DataError("stereo_accuracy: the dataset has no image pairs")
    df = pd.DataFrame(rows)
    table = write_table(df, ctx.results_dir, "stereo_accuracy")
    ctx.tracker.log_metrics(method_means(df, next(iter(methods))))
    ctx.tracker.log_artifact(table)
    ctx.tracker.log_artifact(table.with_suffix(".md"))


def _measure_sequence(seq: Any, split: str, methods: dict[str, Any],
                      max_frames: int) -> list[dict]:
    """Every method's disparity metrics and time on the kept frames of one sequence."""
    rows = []
    ndisp = seq.meta.get("ndisp")
    depth_of = getattr(seq, "disparity_to_depth", seq.calib.disparity_to_depth)
    for i in frame_indices(len(seq), max_frames):
        frame = seq[int(i)]
        gt = (seq.gt_disparity(int(i)) if hasattr(seq, "gt_disparity")
              else seq.calib.depth_to_disparity(frame.depth))
        for name, method in methods.items():
            nd = (16 * math.ceil(int(ndisp) / 16) if ndisp else
                  method.range_for(seq.calib, seq.width))
            t0 = time.perf_counter()
            pred = method.disparity(frame.left, frame.right, nd)
            ms = (time.perf_counter() - t0) * 1000
            rows.append({"method": name, "split": split,
                         "sequence": f"{seq.environment}/{seq.name}",
                         "frame": int(i), **disparity_metrics(pred, gt, depth_of),
                         "time_ms": ms})
    return rows


STAGES = {"evaluate": evaluate}
