"""Rectified stereo calibration (KITTI ``calib.txt``) plus the supervisory depth sensor.

One object carries everything geometry code needs: the shared rectified intrinsics, the
baseline (for disparity <-> depth) and, for simulated data, the supervisory sensor's
intrinsics and extrinsics used by :func:`ipr_exp.data.registration.register_depth`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ipr_exp.data.errors import DataError
from ipr_exp.data.io import atomic_write_text, format_float, is_rotation, read_text

_KEY_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*)$")
_P_KEY_RE = re.compile(r"^P\d+$")
INTRINSICS_RTOL = 1e-5
INTRINSICS_ATOL = 1e-4


def _readonly(a: np.ndarray | None, shape: tuple[int, ...], name: str) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"StereoCalib.{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"StereoCalib.{name} contains non-finite values")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class StereoCalib:
    """Rectified stereo rig (left == right intrinsics) and optional supervisory sensor.

    Arrays are stored as read-only float64 copies so a shared calib cannot be mutated by
    accident. ``eq=False``: numpy fields make value equality ambiguous, so identity is used.
    """

    K: np.ndarray
    baseline_m: float
    K_sup: np.ndarray | None = None
    T_cam_sup: np.ndarray | None = None
    sup_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _readonly(self.K, (3, 3), "K"))
        object.__setattr__(self, "K_sup", _readonly(self.K_sup, (3, 3), "K_sup"))
        object.__setattr__(self, "T_cam_sup", _readonly(self.T_cam_sup, (4, 4), "T_cam_sup"))
        b = float(self.baseline_m)
        if not np.isfinite(b) or b <= 0:
            raise ValueError(f"StereoCalib.baseline_m must be positive, got {b}")
        object.__setattr__(self, "baseline_m", b)
        if self.sup_size is not None:
            w, h = (int(v) for v in self.sup_size)
            if w <= 0 or h <= 0:
                raise ValueError(f"StereoCalib.sup_size must be positive, got {self.sup_size}")
            object.__setattr__(self, "sup_size", (w, h))

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def P_left(self) -> np.ndarray:
        """3x4 projection of the left camera, K [I | 0]."""
        return np.hstack([self.K, np.zeros((3, 1))])

    @property
    def P_right(self) -> np.ndarray:
        """3x4 projection of the right camera, K [I | (-b, 0, 0)] so P[0,3] = -fx * b."""
        P = self.P_left
        P[0, 3] = -self.fx * self.baseline_m
        return P

    def disparity_to_depth(self, disp: np.ndarray) -> np.ndarray:
        """Depth = fx * b / disparity; NaN where disparity <= 0 or not finite."""
        return self._reciprocal(disp)

    def depth_to_disparity(self, depth: np.ndarray) -> np.ndarray:
        """Disparity = fx * b / depth; NaN where depth <= 0 or not finite."""
        return self._reciprocal(depth)

    def _reciprocal(self, x: np.ndarray) -> np.ndarray:
        # The mapping is its own inverse; float32 in -> float32 out (depth maps are float32).
        x = np.asarray(x)
        dtype = np.result_type(x.dtype, np.float32)
        x64 = x.astype(np.float64)
        valid = np.isfinite(x64) & (x64 > 0)
        out = np.full(x64.shape, np.nan)
        out[valid] = self.fx * self.baseline_m / x64[valid]
        return out.astype(dtype)


def _parse_lines(path: Path) -> dict[str, tuple[int, np.ndarray]]:
    """Every non-blank line must be ``KEY: floats``; returns key -> (line number, values)."""
    entries: dict[str, tuple[int, np.ndarray]] = {}
    for lineno, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        m = _KEY_RE.match(line)
        if m is None:
            raise DataError(
                f"{path.name}: line {lineno} is not 'KEY: values': {line.strip()[:60]!r} ({path})"
            )
        key, rest = m.group(1), m.group(2)
        try:
            values = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError as exc:
            raise DataError(
                f"{path.name}: line {lineno} '{key}' has non-numeric values ({path})"
            ) from exc
        if key in entries:
            raise DataError(
                f"{path.name}: line {lineno} '{key}' duplicates line {entries[key][0]} ({path})"
            )
        entries[key] = (lineno, values)
    return entries


def _values(
    path: Path, entries: dict[str, tuple[int, np.ndarray]], key: str, n: int
) -> np.ndarray:
    lineno, values = entries[key]
    if values.size != n:
        raise DataError(
            f"{path.name}: line {lineno} '{key}' has {values.size} values, expected {n} ({path})"
        )
    if not np.all(np.isfinite(values)):
        raise DataError(f"{path.name}: line {lineno} '{key}' has non-finite values ({path})")
    return values


def _check_K(path: Path, lineno: int, key: str, K: np.ndarray) -> None:
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1], atol=1e-9):
        raise DataError(
            f"{path.name}: line {lineno} '{key}' is not a pinhole intrinsic matrix "
            f"(need fx, fy > 0 and last row 0 0 1) ({path})"
        )


def read_calib(path: Path, left_key: str = "P2", right_key: str = "P3") -> StereoCalib:
    """Parse and validate a KITTI-style ``calib.txt`` (unknown keys such as ``Tr`` ignored).

    The baseline is ``(P_left[0,3] - P_right[0,3]) / fx``: equal to ``-P3[0,3] / fx`` for the
    simulator (P2[0,3] = 0) and still correct for real KITTI, whose P2 carries the small
    camera-0 -> camera-2 offset.
    """
    path = Path(path)
    entries = _parse_lines(path)
    for key in (left_key, right_key):
        if key not in entries:
            raise DataError(f"{path.name}: missing key '{key}' ({path})")
    P = {k: _values(path, entries, k, 12).reshape(3, 4) for k in entries if _P_KEY_RE.match(k)}
    Pl, Pr = P[left_key], P[right_key]
    ll, lr = entries[left_key][0], entries[right_key][0]
    _check_K(path, ll, left_key, Pl[:, :3])
    if not np.allclose(Pl[:, :3], Pr[:, :3], rtol=INTRINSICS_RTOL, atol=INTRINSICS_ATOL):
        raise DataError(
            f"{path.name}: line {lr} '{right_key}' intrinsics differ from '{left_key}' "
            f"(line {ll}); expected a rectified pair ({path})"
        )
    K = Pl[:, :3].copy()
    baseline = (Pl[0, 3] - Pr[0, 3]) / K[0, 0]
    if not baseline > 0:
        raise DataError(
            f"{path.name}: line {lr} '{right_key}'[0,3] = {Pr[0, 3]} gives baseline "
            f"{baseline} m; the right camera needs a negative P[0,3] (positive baseline) ({path})"
        )

    K_sup = T_cam_sup = sup_size = None
    if "K_sup" in entries:
        K_sup = _values(path, entries, "K_sup", 9).reshape(3, 3)
        _check_K(path, entries["K_sup"][0], "K_sup", K_sup)
    if "T_cam_sup" in entries:
        T_cam_sup = np.eye(4)
        T_cam_sup[:3, :4] = _values(path, entries, "T_cam_sup", 12).reshape(3, 4)
        if not is_rotation(T_cam_sup[:3, :3]):
            raise DataError(
                f"{path.name}: line {entries['T_cam_sup'][0]} 'T_cam_sup' rotation is not "
                f"orthonormal ({path})"
            )
    if (K_sup is None) != (T_cam_sup is None):
        have, missing = ("K_sup", "T_cam_sup") if K_sup is not None else ("T_cam_sup", "K_sup")
        raise DataError(f"{path.name}: '{have}' present but '{missing}' missing ({path})")
    if "S_sup" in entries:
        s = _values(path, entries, "S_sup", 2)
        if not (np.all(s == np.round(s)) and np.all(s > 0)):
            raise DataError(
                f"{path.name}: line {entries['S_sup'][0]} 'S_sup' must be two positive integers "
                f"(width height), got {s.tolist()} ({path})"
            )
        sup_size = (int(s[0]), int(s[1]))
    return StereoCalib(K=K, baseline_m=float(baseline), K_sup=K_sup, T_cam_sup=T_cam_sup,
                       sup_size=sup_size)


def write_calib(path: Path, calib: StereoCalib) -> None:
    """Write P0..P3 (P0 = P2 = left, P1 = P3 = right) and K_sup / T_cam_sup / S_sup when set."""
    Pl, Pr = calib.P_left, calib.P_right

    def line(key: str, a: np.ndarray) -> str:
        return f"{key}: " + " ".join(format_float(v) for v in np.asarray(a).reshape(-1)) + "\n"

    text = line("P0", Pl) + line("P1", Pr) + line("P2", Pl) + line("P3", Pr)
    if calib.K_sup is not None:
        text += line("K_sup", calib.K_sup)
    if calib.T_cam_sup is not None:
        text += line("T_cam_sup", calib.T_cam_sup[:3, :4])
    if calib.sup_size is not None:
        text += f"S_sup: {calib.sup_size[0]} {calib.sup_size[1]}\n"
    atomic_write_text(Path(path), text)
