"""One rectified stereo pair with ground-truth disparity, as a one-frame sequence.

Stereo benchmarks (Middlebury, ETH3D, KITTI stereo 2012 / 2015) hold single pairs, not
sequences; :class:`StereoPair` gives them the :class:`~ipr_exp.data.Sequence` interface
the stereo parts read (``calib``, ``meta['ndisp']``, frame 0 with ground-truth depth,
``gt_disparity``). Each format's subclass parses its calibration and reads its disparity
files. Every problem raises :class:`DataError` naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import Frame


class StereoPair:
    """A left / right image pair, its calibration and (optionally) its GT disparity file.

    Depth is ``f b / (d + doffs)``: Middlebury's principal points differ by ``doffs``, so
    use :meth:`disparity_to_depth`, not the plain reciprocal of :class:`StereoCalib`.
    """

    has_supervisory = False
    has_tags = False

    def __init__(self, path: Path, name: str, environment: str, calib: StereoCalib,
                 size: tuple[int, int] | None, left: Path, right: Path,
                 disparity: Path | None, doffs: float = 0.0,
                 ndisp: int | None = None) -> None:
        self.path = Path(path)
        self.name, self.environment = name, environment
        self.calib, self.doffs = calib, float(doffs)
        for p in (left, right):
            if not p.is_file():
                raise DataError(f"{p.name}: missing image ({p})")
        self._left, self._right = left, right
        if size is None:  # the calibration does not say: the left image does
            size = self._read(left).shape[1::-1]
        self._size = (int(size[0]), int(size[1]))
        self._disp = disparity if disparity is not None and disparity.exists() else None
        self.meta: dict[str, Any] = {
            "environment": environment, "session": name, "width": self._size[0],
            "height": self._size[1], "doffs": self.doffs, "tag_legend": {}, "ndisp": ndisp,
        }
        self.times = np.zeros(1)
        self.poses = self.reference_poses = None

    # --- what a format defines --------------------------------------------------------

    def read_disparity_file(self, path: Path) -> np.ndarray:
        """The GT disparity file as float32, anything <= 0 or non-finite = unknown."""
        raise NotImplementedError

    # --- the Sequence interface -------------------------------------------------------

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

    @staticmethod
    def _read(path: Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)  # a grey image comes as 3 channels
        if img is None:
            raise DataError(f"{path.name}: cannot decode image ({path})")
        return img

    def _image(self, path: Path) -> np.ndarray:
        img = self._read(path)
        if img.shape[1::-1] != self._size:
            raise DataError(f"{path.name}: size {img.shape[1]}x{img.shape[0]} differs from "
                            f"the pair's {self._size[0]}x{self._size[1]} ({path})")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def gt_disparity(self, i: int = 0) -> np.ndarray:
        """Float32 ground-truth disparity of the left image, NaN = unknown."""
        if self._disp is None:
            raise DataError(f"{self.name}: no ground-truth disparity file ({self.path})")
        d = self.read_disparity_file(self._disp)
        if d.shape[::-1] != self._size:
            raise DataError(f"{self._disp.name}: size {d.shape[1]}x{d.shape[0]} differs "
                            f"from the pair's {self._size[0]}x{self._size[1]} ({self._disp})")
        d = np.array(d, dtype=np.float32)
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
        return Frame(index=0, timestamp=0.0, left=self._image(self._left),
                     right=self._image(self._right), pose=None, depth=depth)

    def __iter__(self) -> Iterator[Frame]:
        yield self[0]

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, path='{self.path}')"

