"""Turn the dataset config's split patterns into loaded sequences, with the loader the
dataset names (each format's loader lives in its own module, beside its reader)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import DictConfig

from ipr_exp.data.errors import DataError
from ipr_exp.data.sequence import Sequence

SPLITS = ("train", "id_test", "ood_test")


#: the loader of each ``dataset.format``, for a dataset node built by hand without a
#: ``loader`` (every ``conf/dataset/*.yaml`` names its own)
FORMAT_LOADERS = {
    "sim": "ipr_exp.data.session_scan.load_sim_split",
    "kitti": "ipr_exp.data.kitti.load_kitti_split",
    "euroc": "ipr_exp.data.euroc.load_euroc_split",
    "middlebury": "ipr_exp.data.middlebury.load_middlebury_split",
    "eth3d": "ipr_exp.data.middlebury.load_eth3d_split",
    "kitti_stereo": "ipr_exp.data.kitti_stereo.load_kitti_stereo_split",
}


def split_loader(dataset: DictConfig) -> Any:
    """The dataset's ``loader`` (a callable (root, patterns, split) -> sequences)."""
    node = dataset.get("loader")
    if not node:
        fmt = str(dataset.get("format", "sim"))
        if fmt not in FORMAT_LOADERS:
            raise DataError(f"dataset.format: unknown format '{fmt}' and no dataset.loader; "
                            f"expected one of {', '.join(FORMAT_LOADERS)}")
        node = {"_target_": FORMAT_LOADERS[fmt], "_partial_": True}
    return instantiate(node)


def resolve_split(dataset: DictConfig, split: str) -> list[Sequence]:
    """Load the sequences of one split with the dataset's ``loader`` (its ``_target_``
    takes the root, the split's patterns and the split's name)."""
    if split not in SPLITS:
        raise DataError(f"unknown split '{split}'; expected one of {SPLITS}")
    return list(split_loader(dataset)(Path(dataset.root), [str(p) for p in dataset[split]], split))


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
    seqs = list(split_loader(dataset)(Path(root or dataset.root), [str(p) for p in patterns],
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
