"""Lazy stereo sequences: the simulator layout of docs/FORMAT.md and real KITTI odometry.

Loading validates everything that is cheap to check up front (meta.json, calibration, frame
counts, missing files) so a broken dataset fails at load time with the file named, while
images are only decoded when a frame is accessed.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipr_exp.data.calib import StereoCalib, read_calib
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import (
    read_depth_png,
    read_json,
    read_poses,
    read_rgb_png,
    read_tags_png,
    read_times,
)

META_REQUIRED_KEYS = (
    "environment", "session", "weather", "seed", "generator_version", "width", "height",
    "fps", "num_frames", "hard_cases", "tag_legend", "complete",
)
_FRAME_NAME_RE = re.compile(r"^\d{6}\.png$")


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


# ----------------------------------------------------------------------------- folder scanning


def _frame_files(folder: Path) -> list[Path]:
    """Sorted frame PNGs of ``folder``; names must be 000000.png, 000001.png, ... with no gap
    (a gap is reported as the missing file)."""
    if not folder.is_dir():
        raise DataError(f"{folder.name}: folder not found ({folder})")
    files = sorted(p for p in folder.iterdir() if p.suffix == ".png" and not p.name.startswith("."))
    for k, p in enumerate(files):
        if not _FRAME_NAME_RE.match(p.name):
            raise DataError(f"{p.name}: unexpected file name, expected NNNNNN.png ({p})")
        if int(p.stem) != k:
            missing = folder / f"{k:06d}.png"
            raise DataError(f"{missing.name}: missing image ({missing})")
    return files


def _check_counts(path: Path, counts: dict[str, int], ref: str, folders: dict[str, Path]) -> None:
    """All streams must have ``counts[ref]`` frames; name each one that differs (and, for a
    short image folder, the first missing file)."""
    n = counts[ref]
    bad = []
    for key, c in counts.items():
        if c == n:
            continue
        msg = f"{key} has {c} frames but {ref} has {n}"
        if key in folders and c < n:
            msg += f" (missing {folders[key] / f'{c:06d}.png'})"
        if key in folders and ref in folders and n < c:
            msg += f" (missing {folders[ref] / f'{n:06d}.png'})"
        bad.append(msg)
    if bad:
        raise DataError(f"frame count mismatch: {'; '.join(bad)} ({path})")


def _read_meta(path: Path) -> dict[str, Any]:
    meta_path = path / "meta.json"
    meta = read_json(meta_path)
    if not isinstance(meta, dict):
        raise DataError(f"meta.json: expected a JSON object ({meta_path})")
    missing = [k for k in META_REQUIRED_KEYS if k not in meta]
    if missing:
        raise DataError(f"meta.json: missing keys {missing} ({meta_path})")
    if meta["complete"] is not True:
        raise DataError(
            f"meta.json: incomplete: generation was interrupted, rerun simulate to resume "
            f"({meta_path})"
        )
    for key in ("width", "height", "num_frames"):
        if not isinstance(meta[key], int) or isinstance(meta[key], bool) or meta[key] < 0:
            raise DataError(f"meta.json: '{key}' must be a non-negative integer, got "
                            f"{meta[key]!r} ({meta_path})")
    return meta


def load_sequence(path: Path) -> Sequence:
    """Load one simulator session folder (docs/FORMAT.md layout) after validating it."""
    path = Path(path)
    if not path.is_dir():
        raise DataError(f"{path.name}: sequence folder not found ({path})")
    meta = _read_meta(path)
    calib = read_calib(path / "calib.txt")
    folders = {"image_2": path / "image_2", "image_3": path / "image_3"}
    for opt in ("depth", "supervisory", "tags"):
        if (path / opt).is_dir():
            folders[opt] = path / opt
    files = {k: _frame_files(f) for k, f in folders.items()}
    poses = read_poses(path / "poses.txt")
    times = read_times(path / "times.txt")
    ref_path = path / "reference_poses.txt"
    ref_poses = read_poses(ref_path) if ref_path.exists() else None
    counts = {k: len(v) for k, v in files.items()}
    counts["poses.txt"] = len(poses)
    counts["times.txt"] = len(times)
    if ref_poses is not None:
        counts["reference_poses.txt"] = len(ref_poses)
    _check_counts(path, counts, "image_2", folders)
    if meta["num_frames"] != counts["image_2"]:
        raise DataError(
            f"meta.json: num_frames={meta['num_frames']} but image_2 has {counts['image_2']} "
            f"frames ({path / 'meta.json'})"
        )
    return Sequence(
        path=path,
        name=path.name,
        environment=str(meta["environment"]),
        calib=calib,
        meta=meta,
        left_files=files["image_2"],
        right_files=files["image_3"],
        times=times,
        poses=poses,
        reference_poses=ref_poses,
        depth_files=files.get("depth"),
        supervisory_files=files.get("supervisory"),
        tags_files=files.get("tags"),
    )


def load_kitti_odometry(root: Path, sequence: str) -> Sequence:
    """Load a real KITTI odometry sequence from ``root/sequences/NN`` (+ ``root/poses/NN.txt``).

    Colour images (image_2/3, calib P2/P3) are used when present, else the grey pair
    (image_0/1, P0/P1) replicated to 3 channels. Poses are optional (test sequences have
    none) and are kept exactly as KITTI gives them: T_world_cam0 in the camera-0 frame,
    even for the colour pair (cam2 is a ~6 cm x-offset of cam0 with the same orientation),
    as ``meta['pose_frame'] == 'camera_0'`` records.
    """
    root = Path(root)
    name = f"{int(sequence):02d}" if str(sequence).isdigit() else str(sequence)
    seq_dir = root / "sequences" / name
    if not seq_dir.is_dir():
        raise DataError(f"{name}: KITTI odometry sequence folder not found ({seq_dir})")
    if (seq_dir / "image_2").is_dir() and (seq_dir / "image_3").is_dir():
        left_key, right_key, gray = "image_2", "image_3", False
        calib = read_calib(seq_dir / "calib.txt", "P2", "P3")
    else:
        left_key, right_key, gray = "image_0", "image_1", True
        calib = read_calib(seq_dir / "calib.txt", "P0", "P1")
    folders = {left_key: seq_dir / left_key, right_key: seq_dir / right_key}
    files = {k: _frame_files(f) for k, f in folders.items()}
    times = read_times(seq_dir / "times.txt")
    counts = {k: len(v) for k, v in files.items()}
    counts["times.txt"] = len(times)
    pose_path = root / "poses" / f"{name}.txt"
    poses = read_poses(pose_path) if pose_path.exists() else None
    if poses is not None:
        counts[f"poses/{name}.txt"] = len(poses)
    _check_counts(seq_dir, counts, left_key, folders)
    meta = {
        "source": "kitti_odometry",
        "environment": "kitti",
        "session": name,
        "cameras": [left_key, right_key],
        "pose_frame": "camera_0",
        "has_poses": poses is not None,
        "num_frames": counts[left_key],
    }
    return Sequence(
        path=seq_dir,
        name=name,
        environment="kitti",
        calib=calib,
        meta=meta,
        left_files=files[left_key],
        right_files=files[right_key],
        times=times,
        poses=poses,
        gray=gray,
    )


def session_folders(env_dir: Path) -> list[Path]:
    """Session folders of one environment: those holding ``meta.json`` or ``image_2``."""
    return sorted(
        p for p in env_dir.iterdir()
        if p.is_dir() and p.name[0] not in "._"
        and ((p / "meta.json").exists() or (p / "image_2").is_dir())
    )


def load_dataset(root: Path, environments: list[str] | None = None) -> list[Sequence]:
    """Load every session under ``root/<environment>/<session>/``, sorted by (env, session).

    A session folder is one holding ``meta.json`` or ``image_2``; hidden folders are skipped.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    found_envs = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name[0] not in "._")
    if environments is None:
        env_names = found_envs
    else:
        unknown = [e for e in environments if not (root / e).is_dir()]
        if unknown:
            raise DataError(f"unknown environments {unknown} in dataset root; found "
                            f"{found_envs} ({root})")
        env_names = sorted(dict.fromkeys(environments))
    sequences: list[Sequence] = []
    for env in env_names:
        for s in session_folders(root / env):
            seq = load_sequence(s)
            if seq.environment != env:
                raise DataError(
                    f"meta.json: environment {seq.environment!r} does not match its folder "
                    f"{env!r} ({s / 'meta.json'})"
                )
            sequences.append(seq)
    if not sequences:
        listing = {e: sorted(p.name for p in (root / e).iterdir()) for e in env_names}
        raise DataError(
            f"no sessions found under dataset root (expected <environment>/<session>/meta.json);"
            f" found {listing if listing else 'nothing'} ({root})"
        )
    return sequences
