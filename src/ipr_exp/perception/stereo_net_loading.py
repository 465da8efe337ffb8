"""Loading a trained stereo net (GA-Net-like by default) from either file it is kept in.

Training leaves Lightning checkpoints (``.ckpt``); the committed default-profile weights
are exported member files (``.pt``, perception/stereo_weights.py). Every user of a
trained net goes through :func:`load_stereo_net`, so both work wherever a path is taken.
"""

from __future__ import annotations

from pathlib import Path

from torch import nn

from ipr_exp.contracts.checkpoints import (
    CheckpointMismatchError,
    checkpoint_class,
    load_net_checkpoint,
)
from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.safe_files import load_torch


def load_stereo_net(path: Path) -> nn.Module:
    """F's net (the class its file names: a GA-Net-like net by default) from a Lightning
    checkpoint (``.ckpt``) or an exported member file (``.pt``: architecture, constructor
    arguments and state dict, perception/stereo_weights.py)."""
    path = Path(path)
    if path.suffix != ".pt":
        return load_net_checkpoint(path)
    if not path.is_file():
        raise FileNotFoundError(f"stereo net weights not found: {path}")
    blob = load_torch(path, "stereo-net member file")
    if not isinstance(blob, dict) or "net_kwargs" not in blob:
        raise CheckpointMismatchError(f"{path.name}: not a stereo-net member file (no "
                                      f"net_kwargs) ({path})")
    # member files exported before the architecture was stored hold a GANetLike
    arch = blob.get("architecture", "GANetLike")
    net = checkpoint_class(arch, GANetLike, path)(**blob["net_kwargs"])
    net.load_state_dict(blob["state_dict"])
    return net
