"""Turn the dataset config's split patterns into loaded sequences."""

from __future__ import annotations

import fnmatch
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig

from ipr_exp.data.errors import DataError
from ipr_exp.data.kitti import load_kitti_odometry
from ipr_exp.data.sequence import Sequence
from ipr_exp.data.session_scan import session_folders
from ipr_exp.data.sim_format import load_sequence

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


def match_patterns(names: list[str], patterns: list[str], split: str, root: Path,
                   what: str) -> list[str]:
    """The names matching a split's glob patterns, in pattern order; a pattern that matches
    nothing is an error naming it and what exists (``what``: "session", "eth3d pair")."""
    chosen: list[str] = []
    for pattern in patterns:
        hits = fnmatch.filter(names, pattern)
        if not hits:
            raise DataError(f"dataset.{split}: pattern '{pattern}' matches no {what} under "
                            f"'{root}' (found: {', '.join(names) or 'none'})")
        chosen.extend(h for h in hits if h not in chosen)
    return chosen


def load_sim_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """Our on-disk format (docs/FORMAT.md): ``<environment>/<session>`` glob patterns."""
    chosen = match_patterns(session_dirs(root), patterns, split, root, "session")
    return [load_sequence(root / rel) for rel in chosen]


def load_kitti_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """KITTI odometry: the patterns are sequence numbers ("00", "05")."""
    return [load_kitti_odometry(root, p) for p in patterns]


def load_euroc_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """EuRoC MAV: the patterns are sequence folders (MH_01_easy), rectified on load."""
    from ipr_exp.data.euroc import load_euroc

    return [load_euroc(root / p) for p in patterns]


def load_middlebury_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """Middlebury-format scene folders (stereo pairs, not sequences) matching the patterns."""
    from ipr_exp.data.middlebury import load_middlebury_split as load

    return load(root, patterns, split)  # type: ignore[return-value]


def load_eth3d_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """ETH3D two-view scene folders: Middlebury's layout (``im0.png``, ``im1.png``,
    ``calib.txt``, ground truth ``disp0GT.pfm`` unpacked into the same folders)."""
    from ipr_exp.data.middlebury import load_middlebury_split as load

    return load(root, patterns, split, environment="eth3d")  # type: ignore[return-value]


def load_kitti_stereo_split(root: Path, patterns: list[str], split: str) -> list[Sequence]:
    """KITTI stereo 2012 / 2015 benchmark pairs: the patterns are pair ids ("000000")."""
    from ipr_exp.data.kitti_stereo import load_kitti_stereo_split as load

    return load(root, patterns, split)  # type: ignore[return-value]


def resolve_split(dataset: DictConfig, split: str) -> list[Sequence]:
    """Load the sequences of one split with the dataset's ``loader`` (its ``_target_``
    takes the root, the split's patterns and the split's name)."""
    if split not in SPLITS:
        raise DataError(f"unknown split '{split}'; expected one of {SPLITS}")
    node = dataset.get("loader") or {  # a config built by hand: the format's own loader
        "_target_": f"ipr_exp.data.splits.load_{dataset.get('format', 'sim')}_split",
        "_partial_": True}
    loader = instantiate(node)
    return list(loader(Path(dataset.root), [str(p) for p in dataset[split]], split))


def resolve_splits(dataset: DictConfig) -> dict[str, list[Sequence]]:
    """Every split's sequences, refusing a sequence that two splits both hold (a test
    session that is also trained on, or scored as in- and out-of-distribution at once)."""
    out = {split: resolve_split(dataset, split) for split in SPLITS if dataset[split]}
    # a custom loader may return what it likes; sequences and pairs have a path
    problems = shared_sessions({s: [str(Path(q.path).resolve()) for q in seqs
                                    if hasattr(q, "path")] for s, seqs in out.items()})
    if problems:
        raise DataError("; ".join(problems))
    return out


def shared_sessions(by_split: dict[str, list[str]]) -> list[str]:
    """One line per session name found in more than one split (names: paths, or what a
    split's patterns match)."""
    owners: dict[str, list[str]] = {}
    for split, names in by_split.items():
        for name in dict.fromkeys(names):
            owners.setdefault(name, []).append(split)
    return [f"'{name}' is in dataset.{' and dataset.'.join(splits)}: a session belongs to "
            "one split only (a test session must never be trained on)"
            for name, splits in owners.items() if len(splits) > 1]


def resolve_held_out(dataset: DictConfig, patterns: list[str], name: str,
                     root: Path | None = None) -> list[Sequence]:
    """The sequences of a set held out of every fit and every test (``name``: what it is
    for, e.g. conformal calibration), read with the dataset's loader under ``root``
    (default: the dataset's); refused when a session is also in one of the dataset's
    splits, since then it is not held out."""
    node = dataset.get("loader") or {
        "_target_": f"ipr_exp.data.splits.load_{dataset.get('format', 'sim')}_split",
        "_partial_": True}
    seqs = list(instantiate(node)(Path(root or dataset.root), [str(p) for p in patterns],
                                  name))
    paths = {str(Path(q.path).resolve()) for q in seqs if hasattr(q, "path")}
    for split in SPLITS:
        if not dataset.get(split):
            continue
        taken = [q for q in resolve_split(dataset, split)
                 if hasattr(q, "path") and str(Path(q.path).resolve()) in paths]
        if taken:
            raise DataError(f"{name}: session '{taken[0].path}' is also in dataset.{split}; "
                            "a held-out set must be in no split")
    return seqs
