"""Middlebury stereo pairs (2014 / 2021 layout) as one-frame sequences.

A pair folder holds ``im0.png`` (left), ``im1.png`` (right), ``disp0.pfm`` or
``disp0GT.pfm`` (left ground-truth disparity, ``inf`` = unknown) and ``calib.txt``
(``cam0=[f 0 cx; 0 f cy; 0 0 1]``, ``doffs``, ``baseline`` in mm, ``width``, ``height``,
optional ``ndisp``). Depth is ``baseline * f / (d + doffs)``: the principal points of the
two cameras differ by ``doffs``, so depth and disparity are not the plain reciprocal of
:class:`~ipr_exp.data.calib.StereoCalib`; use :meth:`MiddleburyPair.disparity_to_depth`.

Every problem raises :class:`DataError` naming the file.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import Frame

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


class MiddleburyPair:
    """One Middlebury pair with the :class:`~ipr_exp.data.Sequence` interface (1 frame)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise DataError(f"{self.path.name}: Middlebury pair folder not found ({self.path})")
        c = read_middlebury_calib(self.path / "calib.txt")
        self.name = self.path.name
        self.environment = "middlebury"
        self.doffs = float(c["doffs"])
        self.calib = StereoCalib(K=c["cam0"], baseline_m=float(c["baseline"]) / 1000.0)
        self._size = (int(c["width"]), int(c["height"]))
        self.meta: dict[str, Any] = {
            "environment": self.environment, "session": self.name, "width": self._size[0],
            "height": self._size[1], "doffs": self.doffs, "tag_legend": {},
            "ndisp": int(c["ndisp"]) if "ndisp" in c else None,
        }
        for name in ("im0.png", "im1.png"):
            if not (self.path / name).is_file():
                raise DataError(f"{name}: missing image ({self.path / name})")
        disp = [self.path / n for n in ("disp0.pfm", "disp0GT.pfm") if (self.path / n).exists()]
        self._disp = disp[0] if disp else None
        self.times = np.zeros(1)
        self.poses = self.reference_poses = None

    has_supervisory = False
    has_tags = False

    @property
    def has_depth(self) -> bool:
        return self._disp is not None

    @property
    def width(self) -> int:
        return self._size[0]

    @property
    def height(self) -> int:
        return self._size[1]

    def __len__(self) -> int:
        return 1

    def _image(self, name: str) -> np.ndarray:
        path = self.path / name
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{name}: cannot decode image ({path})")
        if img.shape[1::-1] != self._size:
            raise DataError(f"{name}: size {img.shape[1]}x{img.shape[0]} differs from "
                            f"calib.txt {self._size[0]}x{self._size[1]} ({path})")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def gt_disparity(self, i: int = 0) -> np.ndarray:
        """Float32 ground-truth disparity of the left image, NaN = unknown."""
        if self._disp is None:
            raise DataError(f"{self.name}: no disp0.pfm or disp0GT.pfm ({self.path})")
        d = read_pfm(self._disp)
        if d.shape[::-1] != self._size:
            raise DataError(f"{self._disp.name}: size {d.shape[1]}x{d.shape[0]} differs from "
                            f"calib.txt {self._size[0]}x{self._size[1]} ({self._disp})")
        d = d.copy()
        d[~np.isfinite(d) | (d <= 0)] = np.nan
        return d

    def disparity_to_depth(self, disp: np.ndarray) -> np.ndarray:
        """Metric depth ``f b / (d + doffs)``; NaN where invalid."""
        d = np.asarray(disp, dtype=np.float64) + self.doffs
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(np.isfinite(d) & (d > 0),
                           self.calib.fx * self.calib.baseline_m / d, np.nan)
        return out.astype(np.float32)

    def __getitem__(self, i: int) -> Frame:
        if i not in (0, -1):
            raise IndexError(f"frame {i} out of range for 1 frame ({self.path})")
        depth = self.disparity_to_depth(self.gt_disparity()) if self.has_depth else None
        return Frame(index=0, timestamp=0.0, left=self._image("im0.png"),
                     right=self._image("im1.png"), pose=None, depth=depth)

    def __iter__(self) -> Iterator[Frame]:
        yield self[0]

    def __repr__(self) -> str:
        return f"MiddleburyPair(name={self.name!r}, path='{self.path}')"


def pair_folders(root: Path) -> list[Path]:
    """``root`` itself when it is a pair, else its sub-folders that hold ``im0.png``."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    if (root / "im0.png").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "im0.png").exists())


def load_middlebury_split(root: Path, patterns: list[str], split: str) -> list[MiddleburyPair]:
    """Pairs whose folder names match the split's glob patterns."""
    folders = pair_folders(root)
    names = [p.name for p in folders]
    chosen: list[Path] = []
    for pattern in patterns:
        hits = [f for f in folders if fnmatch.fnmatch(f.name, pattern)]
        if not hits:
            raise DataError(f"dataset.{split}: pattern '{pattern}' matches no Middlebury pair "
                            f"under '{root}' (found: {', '.join(names) or 'none'})")
        chosen.extend(h for h in hits if h not in chosen)
    return [MiddleburyPair(p) for p in chosen]
