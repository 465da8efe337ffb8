"""The frame folders of a stereo sequence on disk: NNNNNN.png images without gaps, and
the same number of frames in every stream.

Both the simulator layout and KITTI odometry keep frames this way; checking here names
the missing or extra file instead of failing later on a frame index.
"""

from __future__ import annotations

import re
from pathlib import Path

from ipr_exp.data.errors import DataError

_FRAME_NAME_RE = re.compile(r"^\d{6}\.png$")


def frame_files(folder: Path) -> list[Path]:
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


def check_frame_counts(path: Path, counts: dict[str, int], ref: str,
                       folders: dict[str, Path]) -> None:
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
