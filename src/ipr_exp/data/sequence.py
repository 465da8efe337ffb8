"""The stereo sequence every loader returns: a lazily read :class:`Sequence` of
:class:`Frame` objects.

The loaders (sim_format.py, kitti.py, euroc.py) validate everything that is cheap to check
up front (meta.json, calibration, frame counts, missing files) so a broken dataset fails
at load time with the file named; images are only decoded when a frame is accessed.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.data.calib import StereoCalib
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import read_depth_png, read_rgb_png, read_tags_png


@dataclass
class Frame:
    """One stereo frame. ``pose`` is None only for sequences without ground truth
    (KITTI test sequences 11-21)."""

    index: int
    timestamp: float
    left: np.ndarray
    right: np.ndarray
    pose: np.ndarray | None
    depth: np.ndarray | None = None
    supervisory: np.ndarray | None = None
    tags: np.ndarray | None = None
    reference_pose: np.ndarray | None = None


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    """A read-only float64 copy, so frames cannot corrupt the sequence's arrays."""
    if a is None:
        return None
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


class Sequence:
    """A validated, lazily read sequence; ``seq[i]`` decodes frame ``i`` from disk.

    Every image must have the size of the first left image (``width``/``height``); a
    mismatch raises DataError naming the file and both sizes when that frame is read.
    """

    def __init__(
        self,
        path: Path,
        name: str,
        environment: str,
        calib: StereoCalib,
        meta: dict[str, Any],
        left_files: list[Path],
        right_files: list[Path],
        times: np.ndarray,
        poses: np.ndarray | None = None,
        reference_poses: np.ndarray | None = None,
        depth_files: list[Path] | None = None,
        supervisory_files: list[Path] | None = None,
        tags_files: list[Path] | None = None,
        gray: bool = False,
    ) -> None:
        self.path = Path(path)
        self.name = name
        self.environment = environment
        self.calib = calib
        self.meta = meta
        self.times = _readonly(times)
        self.poses = _readonly(poses)
        self.reference_poses = _readonly(reference_poses)
        self._left = list(left_files)
        self._right = list(right_files)
        self._depth = depth_files
        self._sup = supervisory_files
        self._tags = tags_files
        self._gray = gray
        self._size: tuple[int, int] | None = None
        n = len(self._left)
        streams: dict[str, int] = {
            "right images": len(self._right), "times": len(self.times),
        }
        for label, seq in (
            ("poses", poses), ("reference poses", reference_poses), ("depth", depth_files),
            ("supervisory", supervisory_files), ("tags", tags_files),
        ):
            if seq is not None:
                streams[label] = len(seq)
        bad = [f"{k} has {v}" for k, v in streams.items() if v != n]
        if bad:
            raise DataError(f"frame count mismatch: left images has {n}, {', '.join(bad)} "
                            f"({self.path})")

    # -- shape -------------------------------------------------------------------------------

    @property
    def has_depth(self) -> bool:
        return self._depth is not None

    @property
    def has_supervisory(self) -> bool:
        return self._sup is not None

    @property
    def has_tags(self) -> bool:
        return self._tags is not None

    def _expected_size(self) -> tuple[int, int]:
        if self._size is None:
            if not self._left:
                raise DataError(f"sequence has no frames ({self.path})")
            img = read_rgb_png(self._left[0], allow_gray=self._gray)
            size = (img.shape[1], img.shape[0])
            mw, mh = self.meta.get("width"), self.meta.get("height")
            if isinstance(mw, int) and isinstance(mh, int) and (mw, mh) != size:
                raise DataError(
                    f"{self._left[0].name}: image is {size[0]}x{size[1]} but meta.json says "
                    f"{mw}x{mh} ({self._left[0]})"
                )
            self._size = size
        return self._size

    @property
    def width(self) -> int:
        return self._expected_size()[0]

    @property
    def height(self) -> int:
        return self._expected_size()[1]

    def _check_size(self, path: Path, arr: np.ndarray) -> np.ndarray:
        w, h = self._expected_size()
        if arr.shape[:2] != (h, w):
            raise DataError(
                f"{path.name}: size {arr.shape[1]}x{arr.shape[0]} differs from the sequence "
                f"size {w}x{h} (first image {self._left[0].name}) ({path})"
            )
        return arr

    # -- access ------------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._left)

    def __getitem__(self, i: int) -> Frame:
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"frame index must be an int, got {type(i).__name__}")
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"frame {i} out of range for {n} frames ({self.path})")
        i = int(i) % n

        def rgb(p: Path) -> np.ndarray:
            return self._check_size(p, read_rgb_png(p, allow_gray=self._gray))

        def opt(files: list[Path] | None, reader: Any) -> np.ndarray | None:
            return None if files is None else self._check_size(files[i], reader(files[i]))

        return Frame(
            index=i,
            timestamp=float(self.times[i]),
            left=rgb(self._left[i]),
            right=rgb(self._right[i]),
            pose=None if self.poses is None else self.poses[i].copy(),
            depth=opt(self._depth, read_depth_png),
            supervisory=opt(self._sup, read_depth_png),
            tags=opt(self._tags, read_tags_png),
            reference_pose=(
                None if self.reference_poses is None else self.reference_poses[i].copy()
            ),
        )

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        return (f"Sequence(environment={self.environment!r}, name={self.name!r}, "
                f"frames={len(self)}, path='{self.path}')")
