"""Loading a trained GA-Net-like net from either file it is kept in.

Training leaves Lightning checkpoints (``.ckpt``); the committed default-profile weights
are exported member files (``.pt``, perception/stereo_weights.py). Every user of a
trained net goes through :func:`load_stereo_net`, so both work wherever a path is taken.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ipr_exp.perception.stereo_net import GANetLike
from ipr_exp.training.checkpoints import CheckpointMismatchError, load_net_checkpoint


def load_stereo_net(path: Path) -> GANetLike:
    """A GA-Net-like net from a Lightning checkpoint (``.ckpt``) or from an exported
    member file (``.pt``: constructor arguments and state dict, perception/stereo_weights.py)."""
    path = Path(path)
    if path.suffix != ".pt":
        return load_net_checkpoint(path, GANetLike)  # type: ignore[return-value]
    if not path.is_file():
        raise FileNotFoundError(f"stereo net weights not found: {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or "net_kwargs" not in blob:
        raise CheckpointMismatchError(f"{path.name}: not a stereo-net member file (no "
                                      f"net_kwargs) ({path})")
    net = GANetLike(**blob["net_kwargs"])
    net.load_state_dict(blob["state_dict"])
    return net
