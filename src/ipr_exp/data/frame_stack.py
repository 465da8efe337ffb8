"""The frames of a split stacked into arrays, as the learned-stereo stages use them.

Images, ground-truth and supervisory depth, f*b, hard-case tags and a name per frame
(``<environment>/<session>/<index>``), for evenly spaced frames of each session.
"""

from __future__ import annotations

import numpy as np

from ipr_exp.data.errors import DataError
from ipr_exp.data.sampling import frame_indices
from ipr_exp.data.sequence import Sequence


def load_frames(seqs: list[Sequence], max_frames: int, need_supervisory: bool) -> dict:
    """Stack the chosen frames of ``seqs``: images, ground truth, supervisory depth."""
    out: dict[str, list] = {k: [] for k in ("left", "right", "depth", "supervisory", "fxb",
                                            "name", "tags")}
    for seq in seqs:
        if not seq.has_depth:
            raise DataError(f"{seq.path}: no ground-truth depth/ folder; the learned stereo "
                            "net is trained and evaluated against it")
        if need_supervisory and not seq.has_supervisory:
            raise DataError(f"{seq.path}: no supervisory/ folder; IPr is trained on the "
                            "supervisory sensor's depth")
        for i in frame_indices(len(seq), max_frames):
            f = seq[i]
            out["left"].append(f.left)
            out["right"].append(f.right)
            out["depth"].append(f.depth.astype(np.float32))
            sup = f.supervisory if f.supervisory is not None else np.full_like(f.depth, np.nan)
            out["supervisory"].append(sup.astype(np.float32))
            out["fxb"].append(seq.calib.fx * seq.calib.baseline_m)
            # hard-case tags (simulator only; 0 = untagged, also where a dataset has none)
            out["tags"].append(f.tags if f.tags is not None else
                               np.zeros(f.depth.shape, np.uint16))
            out["name"].append(f"{seq.environment}/{seq.name}/{i:06d}")
    if not out["left"]:
        raise DataError("stereo_uncertainty: the split has no frames")
    sizes = {a.shape for a in out["left"]}
    if len(sizes) != 1:
        raise DataError(f"stereo_uncertainty: sessions of one split differ in image size: "
                        f"{sorted(sizes)}")
    return {k: np.stack(v) if k != "name" else np.array(v) for k, v in out.items()}


def subset_frames(frames: dict, idx: list[int]) -> dict:
    return {k: v[idx] for k, v in frames.items()}


def gt_disparity(frames: dict) -> np.ndarray:
    """Ground-truth disparity (px) of every frame; NaN where depth is missing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([fxb / np.where(d > 0, d, np.nan)
                         for d, fxb in zip(frames["depth"], frames["fxb"], strict=True)]
                        ).astype(np.float32)
