"""Atomic writers and validating readers for the on-disk sequence format (docs/FORMAT.md).

Writers go through a temporary file in the destination folder and ``os.replace`` so a killed
simulator never leaves a half-written PNG or text file that a later run would trust. Readers
check dtype, shape and values and raise :class:`DataError` naming the file.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ipr_exp.atomic_io import atomic_write_bytes, atomic_write_text
from ipr_exp.data.errors import DataError

PNG_COMPRESSION = 3
"""Fixed so identical arrays always produce identical PNG bytes (reproducible hashes)."""

DEPTH_SCALE = 1000.0
"""Depth PNGs store millimetres."""

MAX_DEPTH_M = 65.535
"""Largest depth representable in a uint16 millimetre PNG."""

ORTHONORMAL_TOL = 1e-3


def write_json_atomic(path: Path, obj: Any, sort_keys: bool = False) -> None:
    """Write ``obj`` as indented JSON atomically (meta.json is the 'complete' marker, so a
    torn write must be impossible)."""
    text = json.dumps(obj, indent=2, sort_keys=sort_keys, allow_nan=False) + "\n"
    atomic_write_text(path, text)


def read_json(path: Path) -> Any:
    """Read a JSON file; missing or invalid JSON raises DataError naming the file."""
    path = Path(path)
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"{path.name}: invalid JSON: {exc} ({path})") from exc


# ----------------------------------------------------------------------------- PNG helpers


def _encode_png(path: Path, img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:
        raise DataError(f"{path.name}: PNG encoding failed ({path})")
    return buf.tobytes()


def _read_png(path: Path) -> np.ndarray:
    """Decode a PNG with its stored bit depth and channels; DataError if missing or corrupt."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path.name}: file not found ({path})")
    # imdecode on bytes instead of imread: works for non-ASCII paths and never warns to stderr.
    raw = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED) if raw.size else None
    if img is None:
        raise DataError(f"{path.name}: unreadable or corrupt image ({path})")
    return img


def write_rgb_png(path: Path, rgb: np.ndarray) -> None:
    """Write an HxWx3 uint8 RGB image (converted to OpenCV's BGR order on disk)."""
    path = Path(path)
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise DataError(
            f"{path.name}: expected HxWx3 uint8 RGB, got shape {rgb.shape} dtype {rgb.dtype} "
            f"({path})"
        )
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    atomic_write_bytes(path, _encode_png(path, bgr))


def write_gray_png(path: Path, img: np.ndarray) -> None:
    """Write an HxW uint8 single-channel image (a label or mask), atomically."""
    path = Path(path)
    img = np.asarray(img)
    if img.dtype != np.uint8 or img.ndim != 2:
        raise DataError(f"{path.name}: expected HxW uint8, got shape {img.shape} dtype "
                        f"{img.dtype} ({path})")
    atomic_write_bytes(path, _encode_png(path, np.ascontiguousarray(img)))


def read_rgb_png(path: Path, allow_gray: bool = False) -> np.ndarray:
    """Read an 8-bit colour PNG as HxWx3 uint8 RGB.

    ``allow_gray`` replicates a single-channel image to three channels (KITTI image_0/1).
    """
    path = Path(path)
    img = _read_png(path)
    if img.dtype != np.uint8:
        raise DataError(f"{path.name}: expected 8-bit image, got {img.dtype} ({path})")
    if img.ndim == 2:
        if not allow_gray:
            raise DataError(f"{path.name}: expected 3 channels, got a grey image ({path})")
        return np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] != 3:
        raise DataError(f"{path.name}: expected 3 channels, got shape {img.shape} ({path})")
    return np.ascontiguousarray(img[:, :, ::-1])


def _read_uint16_png(path: Path, what: str) -> np.ndarray:
    img = _read_png(path)
    if img.ndim != 2 or img.dtype != np.uint16:
        raise DataError(
            f"{path.name}: expected single-channel uint16 {what} PNG, got shape {img.shape} "
            f"dtype {img.dtype} ({path})"
        )
    return img


def _require_2d(path: Path, arr: np.ndarray, what: str) -> None:
    if arr.ndim != 2 or arr.size == 0:
        raise DataError(f"{path.name}: expected a non-empty HxW {what}, got {arr.shape} ({path})")


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Metres -> uint16 millimetres, rounded; NaN, inf, <= 0 and beyond 65.535 m become 0.

    The range test is on the rounded millimetres, so float32(65.535) (= 65.53500366...)
    still maps to 65535 rather than being dropped by float representation error.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    finite = np.isfinite(d) & (d > 0)
    mm_f = np.zeros(d.shape)
    mm_f[finite] = np.rint(d[finite] * DEPTH_SCALE)
    valid = finite & (mm_f <= np.iinfo(np.uint16).max)
    mm = np.zeros(d.shape, dtype=np.uint16)
    mm[valid] = mm_f[valid].astype(np.uint16)
    return mm


def write_depth_png(path: Path, depth_m: np.ndarray) -> None:
    """Write a float HxW depth map in metres as a uint16 millimetre PNG (0 = invalid)."""
    path = Path(path)
    depth_m = np.asarray(depth_m)
    _require_2d(path, depth_m, "depth map")
    if not np.issubdtype(depth_m.dtype, np.floating):
        raise DataError(f"{path.name}: depth must be float metres, got {depth_m.dtype} ({path})")
    atomic_write_bytes(path, _encode_png(path, depth_to_mm(depth_m)))


def read_depth_png(path: Path) -> np.ndarray:
    """Read a uint16 millimetre depth PNG as float32 metres with NaN where the value is 0."""
    mm = _read_uint16_png(Path(path), "depth")
    depth = mm.astype(np.float32) / np.float32(DEPTH_SCALE)
    depth[mm == 0] = np.nan
    return depth


def write_tags_png(path: Path, tags: np.ndarray) -> None:
    """Write an HxW hard-case bitmask as a uint16 PNG (integer input must fit in uint16)."""
    path = Path(path)
    tags = np.asarray(tags)
    _require_2d(path, tags, "tag map")
    if tags.dtype != np.uint16:
        if not np.issubdtype(tags.dtype, np.integer) or (
            tags.size and (tags.min() < 0 or tags.max() > np.iinfo(np.uint16).max)
        ):
            raise DataError(f"{path.name}: tags must be uint16, got {tags.dtype} ({path})")
        tags = tags.astype(np.uint16)
    atomic_write_bytes(path, _encode_png(path, tags))


def read_tags_png(path: Path) -> np.ndarray:
    """Read a uint16 hard-case bitmask PNG."""
    return _read_uint16_png(Path(path), "tags")


# ----------------------------------------------------------------------------- text files


def format_float(v: float) -> str:
    """Shortest text that round-trips the float exactly (deterministic, lossless)."""
    return repr(float(v))


def read_text(path: Path) -> str:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path.name}: file not found ({path})")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path.name}: unreadable: {exc} ({path})") from exc


def _numeric_rows(path: Path) -> Iterable[tuple[int, list[float]]]:
    """Yield (1-based line number, values) for each line; trailing blank lines are ignored,
    blank lines in the middle are an error (they would silently shift frame indices)."""
    lines = read_text(path).rstrip().splitlines()
    for lineno, line in enumerate(lines, start=1):
        parts = line.split()
        try:
            values = [float(p) for p in parts]
        except ValueError as exc:
            raise DataError(
                f"{path.name}: line {lineno} is not numeric: {line.strip()[:60]!r} ({path})"
            ) from exc
        yield lineno, values


def is_rotation(R: np.ndarray, tol: float = ORTHONORMAL_TOL) -> bool:
    """True when R is orthonormal with determinant +1 within ``tol``."""
    R = np.asarray(R, dtype=np.float64)
    return bool(
        np.all(np.isfinite(R))
        and np.abs(R @ R.T - np.eye(3)).max() <= tol
        and abs(np.linalg.det(R) - 1.0) <= tol
    )


def write_poses(path: Path, poses: np.ndarray) -> None:
    """Write (N,4,4) (or (N,3,4)) poses as KITTI lines of 12 values (top 3x4 rows)."""
    path = Path(path)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] not in ((4, 4), (3, 4)):
        raise DataError(f"{path.name}: poses must be (N,4,4), got {poses.shape} ({path})")
    if not np.all(np.isfinite(poses)):
        raise DataError(f"{path.name}: poses contain non-finite values ({path})")
    lines = [" ".join(format_float(v) for v in p[:3, :4].reshape(-1)) for p in poses]
    atomic_write_text(path, "".join(line + "\n" for line in lines))


def read_poses(path: Path) -> np.ndarray:
    """Read KITTI pose lines into (N,4,4) float64; each must be 12 finite values with an
    orthonormal rotation (1e-3), otherwise DataError naming the file and line."""
    path = Path(path)
    out = []
    for lineno, values in _numeric_rows(path):
        if len(values) != 12:
            raise DataError(
                f"{path.name}: line {lineno} has {len(values)} values, expected 12 ({path})"
            )
        T = np.eye(4)
        T[:3, :4] = np.asarray(values).reshape(3, 4)
        if not np.all(np.isfinite(T)):
            raise DataError(f"{path.name}: line {lineno} has non-finite values ({path})")
        if not is_rotation(T[:3, :3]):
            raise DataError(
                f"{path.name}: line {lineno} rotation is not orthonormal (tol "
                f"{ORTHONORMAL_TOL}) ({path})"
            )
        out.append(T)
    return np.stack(out) if out else np.zeros((0, 4, 4))


def write_times(path: Path, t: np.ndarray) -> None:
    """Write one timestamp (seconds) per line."""
    path = Path(path)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise DataError(f"{path.name}: times must be a finite 1-D array, got {t.shape} ({path})")
    atomic_write_text(path, "".join(format_float(v) + "\n" for v in t))


def read_times(path: Path) -> np.ndarray:
    """Read timestamps as float64 (N,); one finite value per line, non-decreasing."""
    path = Path(path)
    out: list[float] = []
    for lineno, values in _numeric_rows(path):
        if len(values) != 1:
            raise DataError(
                f"{path.name}: line {lineno} has {len(values)} values, expected 1 ({path})"
            )
        v = values[0]
        if not np.isfinite(v):
            raise DataError(f"{path.name}: line {lineno} is not finite ({path})")
        if out and v < out[-1]:
            raise DataError(
                f"{path.name}: line {lineno} time {v} is earlier than the previous "
                f"{out[-1]} (times must be non-decreasing) ({path})"
            )
        out.append(v)
    return np.asarray(out, dtype=np.float64)
