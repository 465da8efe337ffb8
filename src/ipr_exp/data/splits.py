"""Turn the dataset config's split patterns into loaded sequences."""

from __future__ import annotations

import fnmatch
from pathlib import Path

from omegaconf import DictConfig

from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import (
    Sequence,
    load_kitti_odometry,
    load_sequence,
    session_folders,
)

SPLITS = ("train", "id_test", "ood_test")


def session_dirs(root: Path) -> list[str]:
    """Every ``<environment>/<session>`` folder under a sim-format root."""
    if not root.is_dir():
        raise DataError(f"{root.name}: dataset root not found ({root})")
    return [
        f"{env.name}/{sess.name}"
        for env in sorted(root.iterdir()) if env.is_dir() and env.name[0] not in "._"
        for sess in session_folders(env)
    ]


def resolve_split(dataset: DictConfig, split: str) -> list[Sequence]:
    """Load the sequences of one split; a pattern that matches nothing is an error."""
    if split not in SPLITS:
        raise DataError(f"unknown split '{split}'; expected one of {SPLITS}")
    root = Path(dataset.root)
    patterns = [str(p) for p in dataset[split]]
    if str(dataset.format) == "kitti":
        return [load_kitti_odometry(root, p) for p in patterns]
    if str(dataset.format) == "euroc":
        from ipr_exp.data.euroc import load_euroc

        return [load_euroc(root / p) for p in patterns]
    if str(dataset.format) == "middlebury":
        from ipr_exp.data.middlebury import load_middlebury_split

        return load_middlebury_split(root, patterns, split)  # type: ignore[return-value]
    available = session_dirs(root)
    chosen: list[str] = []
    for pattern in patterns:
        hits = fnmatch.filter(available, pattern)
        if not hits:
            raise DataError(
                f"dataset.{split}: pattern '{pattern}' matches no session under '{root}' "
                f"(found: {', '.join(available) or 'none'})"
            )
        chosen.extend(h for h in hits if h not in chosen)
    return [load_sequence(root / rel) for rel in chosen]


def resolve_splits(dataset: DictConfig) -> dict[str, list[Sequence]]:
    return {split: resolve_split(dataset, split) for split in SPLITS if dataset[split]}
