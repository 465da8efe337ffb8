"""Loader for the simulator's session layout (docs/FORMAT.md): meta.json, calib.txt,
poses.txt, times.txt and the image_2 / image_3 / depth / supervisory / tags folders."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ipr_exp.data.calib import read_calib
from ipr_exp.data.errors import DataError
from ipr_exp.data.frame_folders import check_frame_counts, frame_files
from ipr_exp.data.io import read_json, read_poses, read_times
from ipr_exp.data.sequence import Sequence

META_REQUIRED_KEYS = (
    "environment", "session", "weather", "seed", "generator_version", "width", "height",
    "fps", "num_frames", "hard_cases", "tag_legend", "complete",
)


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
    files = {k: frame_files(f) for k, f in folders.items()}
    poses = read_poses(path / "poses.txt")
    times = read_times(path / "times.txt")
    ref_path = path / "reference_poses.txt"
    ref_poses = read_poses(ref_path) if ref_path.exists() else None
    counts = {k: len(v) for k, v in files.items()}
    counts["poses.txt"] = len(poses)
    counts["times.txt"] = len(times)
    if ref_poses is not None:
        counts["reference_poses.txt"] = len(ref_poses)
    check_frame_counts(path, counts, "image_2", folders)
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
