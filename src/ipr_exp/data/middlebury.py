"""Middlebury stereo pairs (2014 / 2021 layout, also ETH3D's two-view layout) as one-frame
sequences.

A pair folder holds ``im0.png`` (left), ``im1.png`` (right), ``disp0.pfm`` or
``disp0GT.pfm`` (left ground-truth disparity, ``inf`` = unknown) and ``calib.txt``
(``cam0=[f 0 cx; 0 f cy; 0 0 1]``, ``doffs``, ``baseline`` in mm, ``width``, ``height``,
optional ``ndisp``). Depth is ``baseline * f / (d + doffs)``: the principal points of the
two cameras differ by ``doffs``, so depth and disparity are not the plain reciprocal of
:class:`~ipr_exp.data.calib.StereoCalib`; use :meth:`MiddleburyPair.disparity_to_depth`.

Every problem raises :class:`DataError` naming the file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.patterns import match_patterns
from ipr_exp.data.stereo_pair import StereoPair

_REQUIRED = ("cam0", "doffs", "baseline", "width", "height")
_MATRIX_RE = re.compile(r"^\[(.*)\]$")


def read_pfm(path: Path) -> np.ndarray:
    """A single-channel PFM as float32 (rows top to bottom, as images are stored)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path.name}: file not found ({path})")
    with path.open("rb") as f:
        header = f.readline().strip()
        if header not in (b"Pf", b"PF"):
            raise DataError(f"{path.name}: not a PFM file (header {header[:8]!r}) ({path})")
        try:
            w, h = (int(v) for v in f.readline().split())
            scale = float(f.readline().strip())
        except ValueError as err:
            raise DataError(f"{path.name}: corrupt PFM header ({path})") from err
        channels = 3 if header == b"PF" else 1
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    if data.size != w * h * channels:
        raise DataError(f"{path.name}: expected {w}x{h}x{channels} floats, found {data.size} "
                        f"({path})")
    img = data.reshape(h, w, channels)[::-1]
    return np.ascontiguousarray(img[..., 0] if channels == 1 else img.mean(axis=2),
                                dtype=np.float32)


def write_pfm(path: Path, img: np.ndarray) -> None:
    """Write a single-channel float32 PFM (little endian), for tests and tools."""
    img = np.asarray(img, dtype="<f4")
    h, w = img.shape
    with Path(path).open("wb") as f:
        f.write(f"Pf\n{w} {h}\n-1.0\n".encode())
        f.write(np.ascontiguousarray(img[::-1]).tobytes())


def read_middlebury_calib(path: Path) -> dict[str, Any]:
    """Parse ``calib.txt``: ``key=value`` lines, matrices as ``[a b c; d e f; g h i]``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path.name}: missing Middlebury calibration file ({path})")
    values: dict[str, Any] = {}
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if not line.strip():
            continue
        if "=" not in line:
            raise DataError(f"{path.name}: line {lineno} is not 'key=value': "
                            f"{line.strip()[:60]!r} ({path})")
        key, raw = (s.strip() for s in line.split("=", 1))
        m = _MATRIX_RE.match(raw)
        try:
            if m:
                rows = [[float(v) for v in r.split()] for r in m.group(1).split(";")]
                values[key] = np.array(rows, dtype=np.float64)
            else:
                values[key] = float(raw)
        except ValueError as err:
            raise DataError(f"{path.name}: line {lineno} '{key}' is not numeric ({path})") from err
    missing = [k for k in _REQUIRED if k not in values]
    if missing:
        raise DataError(f"{path.name}: missing keys {missing} ({path})")
    cam0 = values["cam0"]
    if not isinstance(cam0, np.ndarray) or cam0.shape != (3, 3) or cam0[0, 0] <= 0:
        raise DataError(f"{path.name}: 'cam0' must be a 3x3 intrinsic matrix ({path})")
    if not float(values["baseline"]) > 0:
        raise DataError(f"{path.name}: 'baseline' must be positive ({path})")
    return values


class MiddleburyPair(StereoPair):
    """One Middlebury-format pair (Middlebury 2014 / 2021, ETH3D two-view) as a one-frame
    sequence; ``environment`` names the benchmark it came from."""

    def __init__(self, path: Path, environment: str = "middlebury") -> None:
        path = Path(path)
        if not path.is_dir():
            raise DataError(f"{path.name}: {environment} pair folder not found ({path})")
        c = read_middlebury_calib(path / "calib.txt")
        disp = [path / n for n in ("disp0.pfm", "disp0GT.pfm") if (path / n).exists()]
        super().__init__(path, path.name, environment,
                         StereoCalib(K=c["cam0"], baseline_m=float(c["baseline"]) / 1000.0),
                         (int(c["width"]), int(c["height"])), path / "im0.png",
                         path / "im1.png", disp[0] if disp else None, float(c["doffs"]),
                         int(c["ndisp"]) if "ndisp" in c else None)

    def read_disparity_file(self, path: Path) -> np.ndarray:
        return read_pfm(path)


def pair_folders(root: Path) -> list[Path]:
    """``root`` itself when it is a pair, else its sub-folders that hold ``im0.png``."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    if (root / "im0.png").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "im0.png").exists())


def load_middlebury_split(root: Path, patterns: list[str], split: str,
                          environment: str = "middlebury") -> list[MiddleburyPair]:
    """Pairs whose folder names match the split's glob patterns."""
    folders = {p.name: p for p in pair_folders(root)}
    names = match_patterns(list(folders), patterns, split, Path(root), f"{environment} pair")
    return [MiddleburyPair(folders[n], environment) for n in names]


def load_eth3d_split(root: Path, patterns: list[str], split: str) -> list[MiddleburyPair]:
    """ETH3D two-view scene folders: Middlebury's layout (``im0.png``, ``im1.png``,
    ``calib.txt``, ground truth ``disp0GT.pfm`` unpacked into the same folders)."""
    return load_middlebury_split(root, patterns, split, environment="eth3d")
