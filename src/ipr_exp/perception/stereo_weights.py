"""Committed Ensemble weights for the learned stereo net, with their provenance.

On two CPU cores, training F's members from scratch inside the default run's budget
stops short of a working matcher, so the default profile starts from weights that this
project's own training produced at a longer schedule (``make stereo-weights``). They are
used only when they are what the run would have trained: the same architecture, the
same training data (hash of the fit frames and their ground truth) and the same member
seeds; otherwise the run trains from scratch with the profile's schedule and says so.
Every file's SHA-256 is checked on load: a corrupt or edited file is an error.

``provenance.json`` holds the command, the git commit, the part's config, the data hash,
each member's seed, file hash and validation curve, and F's accuracy on the splits.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path
from typing import Any

import torch

from ipr_exp.atomic_io import atomic_open, atomic_write_text
from ipr_exp.components import dotted_path
from ipr_exp.contracts.checkpoints import CheckpointMismatchError
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.perception.stereo_net_loading import load_stereo_net

log = logging.getLogger(__name__)

PROVENANCE = "provenance.json"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_members(folder: Path, nets: list[GANetLike], seeds: list[int],
                   curves: list[list[dict[str, float]]], info: dict[str, Any]) -> Path:
    """Write ``member<k>.pt`` (state dict and constructor arguments) and provenance."""
    folder.mkdir(parents=True, exist_ok=True)
    members = []
    for k, (net, seed, curve) in enumerate(zip(nets, seeds, curves, strict=True)):
        path = folder / f"member{k}.pt"
        state = {name: t.detach().clone() for name, t in net.state_dict().items()}
        with atomic_open(path) as fh:
            torch.save({"architecture": dotted_path(type(net)),
                        "net_kwargs": dict(net.hparams_dict), "state_dict": state}, fh)
        members.append({"file": path.name, "sha256": _sha256(path), "seed": int(seed),
                        "val_history": curve})
    prov = {**info, "members": members}
    out = folder / PROVENANCE
    atomic_write_text(out, json.dumps(prov, indent=2, sort_keys=True))
    return out


def add_metrics(folder: Path, metrics: dict[str, Any]) -> None:
    """Record F's measured accuracy next to the weights (after the perceive stage)."""
    path = folder / PROVENANCE
    prov = json.loads(path.read_text())
    prov["metrics"] = metrics
    atomic_write_text(path, json.dumps(prov, indent=2, sort_keys=True))


def read_provenance(folder: Path) -> dict[str, Any]:
    path = Path(folder) / PROVENANCE
    if not path.is_file():
        raise FileNotFoundError(f"stereo weights: {path} not found (regenerate them with "
                                "`make stereo-weights`, or set "
                                "stereo_uncertainty.weights.init=null to train from scratch)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"stereo weights: {path} is not valid JSON ({err})") from None


def why_not_usable(prov: dict[str, Any], net_kwargs: dict[str, Any], data_hash: str,
                   seeds: list[int], architecture: str | None = None) -> str | None:
    """Why committed weights are not what this run would train (None: they are).
    Provenance without an ``architecture`` (written before it was stored) is a GANetLike."""
    have_arch = prov.get("architecture", dotted_path(GANetLike))
    if architecture is not None and have_arch != architecture:
        return f"they hold a {have_arch}, not the configured {architecture}"
    if dict(prov.get("net_kwargs", {})) != dict(net_kwargs):
        return (f"they were trained for another architecture ({prov.get('net_kwargs')} vs "
                f"config {net_kwargs})")
    if prov.get("data_hash") != data_hash:
        return (f"they were trained on other data (data hash {prov.get('data_hash')}, this "
                f"run's training frames {data_hash})")
    have = [int(m["seed"]) for m in prov.get("members", [])]
    if have != list(seeds):
        return f"their member seeds {have} are not this run's {list(seeds)}"
    return None


def load_members(folder: Path, prov: dict[str, Any]) -> list[GANetLike]:
    """The members' nets, each file checked against its recorded SHA-256."""
    nets = []
    for m in prov["members"]:
        path = Path(folder) / m["file"]
        if not path.is_file():
            raise FileNotFoundError(f"stereo weights: {path} not found (listed in "
                                    f"{Path(folder) / PROVENANCE})")
        if _sha256(path) != m["sha256"]:
            raise CheckpointMismatchError(
                f"stereo weights: {path} does not match its SHA-256 in {PROVENANCE} (the "
                "file was changed or is corrupt); regenerate with `make stereo-weights`")
        nets.append(load_stereo_net(path).eval())
    return nets


def member_files(folder: Path, prov: dict[str, Any]) -> list[Path]:
    return [Path(folder) / m["file"] for m in prov["members"]]
