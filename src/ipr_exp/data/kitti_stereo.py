"""KITTI stereo benchmark pairs (2012 and 2015 layouts) as one-frame sequences.

The root is a benchmark split folder (``training/``; a folder holding ``training/`` is read
as that) with, per pair ``NNNNNN``, the reference frame ``NNNNNN_10.png``:

- **2015** (scene flow): ``image_2/`` left, ``image_3/`` right (colour),
  ``disp_occ_0/`` (else ``disp_noc_0/``) ground truth, ``calib_cam_to_cam/NNNNNN.txt``
  with ``P_rect_02`` / ``P_rect_03``;
- **2012**: ``image_0/`` left, ``image_1/`` right (grey; the ground truth is the grey left
  camera's), ``disp_occ/`` (else ``disp_noc/``), ``calib/NNNNNN.txt`` with ``P0`` / ``P1``.

Disparity PNGs are 16-bit, ``disparity = value / 256``, 0 = unknown. The baseline is
``(P_left[0,3] - P_right[0,3]) / fx``. Testing folders (no ground truth) load too, with
``has_depth`` false. Every problem raises :class:`DataError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import read_text
from ipr_exp.data.patterns import match_patterns
from ipr_exp.data.stereo_pair import StereoPair

#: the reference frame of each pair (``_11`` is the next frame, for scene flow)
FRAME_SUFFIX = "_10.png"


@dataclass(frozen=True)
class KittiStereoLayout:
    """Which folders and calibration keys a KITTI stereo benchmark uses."""

    name: str
    left: str
    right: str
    disparity: tuple[str, ...]
    calib_dir: str
    left_key: str
    right_key: str


LAYOUTS = (
    KittiStereoLayout("kitti2015", "image_2", "image_3", ("disp_occ_0", "disp_noc_0"),
                      "calib_cam_to_cam", "P_rect_02", "P_rect_03"),
    KittiStereoLayout("kitti2012", "image_0", "image_1", ("disp_occ", "disp_noc"),
                      "calib", "P0", "P1"),
)


def read_kitti_stereo_calib(path: Path, left_key: str, right_key: str) -> StereoCalib:
    """The rectified pair's calibration from ``KEY: numbers`` lines; lines that are not
    numbers (2015's ``calib_time``) are skipped unless they are the keys needed."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path.name}: missing KITTI calibration file ({path})")
    P: dict[str, np.ndarray] = {}
    for lineno, line in enumerate(read_text(path).splitlines(), start=1):
        key, sep, rest = line.partition(":")
        key = key.strip()
        if not sep or key not in (left_key, right_key):
            continue
        try:
            values = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError as err:
            raise DataError(f"{path.name}: line {lineno} '{key}' is not numeric ({path})") \
                from err
        if values.size != 12 or not np.all(np.isfinite(values)):
            raise DataError(f"{path.name}: line {lineno} '{key}' needs 12 finite numbers, "
                            f"found {values.size} ({path})")
        P[key] = values.reshape(3, 4)
    missing = [k for k in (left_key, right_key) if k not in P]
    if missing:
        raise DataError(f"{path.name}: missing keys {missing} ({path})")
    Pl, Pr = P[left_key], P[right_key]
    if Pl[0, 0] <= 0 or not np.allclose(Pl[:, :3], Pr[:, :3], rtol=1e-5, atol=1e-4):
        raise DataError(f"{path.name}: '{left_key}' and '{right_key}' are not a rectified "
                        f"pair (intrinsics differ or focal <= 0) ({path})")
    baseline = (Pl[0, 3] - Pr[0, 3]) / Pl[0, 0]
    if not baseline > 0:
        raise DataError(f"{path.name}: '{right_key}'[0,3] gives baseline {baseline:.4g} m; "
                        f"expected the right camera to the right ({path})")
    return StereoCalib(K=Pl[:, :3].copy(), baseline_m=float(baseline))


class KittiStereoPair(StereoPair):
    """Pair ``NNNNNN`` of a KITTI stereo benchmark folder."""

    def __init__(self, folder: Path, name: str, layout: KittiStereoLayout) -> None:
        folder = Path(folder)
        calib = read_kitti_stereo_calib(folder / layout.calib_dir / f"{name}.txt",
                                        layout.left_key, layout.right_key)
        disp = next((folder / d / f"{name}{FRAME_SUFFIX}" for d in layout.disparity
                     if (folder / d / f"{name}{FRAME_SUFFIX}").exists()), None)
        super().__init__(folder, name, "kitti_stereo", calib, None,
                         folder / layout.left / f"{name}{FRAME_SUFFIX}",
                         folder / layout.right / f"{name}{FRAME_SUFFIX}", disp)
        self.meta["layout"] = layout.name

    def read_disparity_file(self, path: Path) -> np.ndarray:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise DataError(f"{path.name}: cannot decode disparity PNG ({path})")
        if raw.ndim != 2 or raw.dtype != np.uint16:
            raise DataError(f"{path.name}: expected a 16-bit single-channel disparity PNG, "
                            f"found {raw.dtype} with shape {raw.shape} ({path})")
        return raw.astype(np.float32) / 256.0  # 0 stays 0: unknown


def kitti_stereo_layout(root: Path) -> tuple[Path, KittiStereoLayout]:
    """The folder holding the pairs (``root`` or ``root/training``) and its layout."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    for folder in (root, root / "training"):
        for layout in LAYOUTS:
            if (folder / layout.left).is_dir() and (folder / layout.right).is_dir():
                return folder, layout
    wanted = ", ".join(f"{lay.left}/ + {lay.right}/" for lay in LAYOUTS)
    raise DataError(f"{root.name}: not a KITTI stereo folder: expected {wanted} in it or in "
                    f"its training/ ({root})")


def load_kitti_stereo_split(root: Path, patterns: list[str],
                            split: str) -> list[KittiStereoPair]:
    """Pairs whose ids (``000000``) match the split's glob patterns."""
    folder, layout = kitti_stereo_layout(root)
    names = sorted(p.name[:-len(FRAME_SUFFIX)]
                   for p in (folder / layout.left).glob(f"*{FRAME_SUFFIX}"))
    chosen = match_patterns(names, patterns, split, folder, f"KITTI stereo pair ({layout.name})")
    return [KittiStereoPair(folder, n, layout) for n in chosen]
