"""Loading our Lightning checkpoints into plain nets, refusing another architecture.

Every learned part's Lightning module saves the architecture's class name and its
constructor arguments as hyper-parameters; :func:`load_net_checkpoint` rebuilds the
net from them and says clearly when a checkpoint holds something else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn


class CheckpointMismatchError(ValueError):
    """A checkpoint that was written by another architecture or configuration."""



def load_net_checkpoint(path: Path, cls: type[nn.Module], expected: dict[str, Any] | None = None,
                        key: str = "net_kwargs") -> nn.Module:
    """Build ``cls`` from a Lightning checkpoint written by our modules, checking that it
    holds the same architecture (class and constructor arguments) that config asks for."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    hp = ckpt.get("hyper_parameters", {}) if isinstance(ckpt, dict) else {}
    arch = hp.get("architecture")
    if arch != cls.__name__:
        raise CheckpointMismatchError(
            f"{path.name}: checkpoint holds a {arch or 'non-ipr_exp'} model, not a "
            f"{cls.__name__} ({path})")
    kwargs = dict(hp.get(key, {}))
    if expected is not None:
        diff = {k: (kwargs.get(k), v) for k, v in expected.items() if kwargs.get(k) != v}
        if diff:
            text = ", ".join(f"{k}: checkpoint {a!r} vs config {b!r}"
                             for k, (a, b) in sorted(diff.items()))
            raise CheckpointMismatchError(
                f"{path.name}: checkpoint was trained with another configuration ({text}); "
                f"delete it or match the config ({path})")
    net = cls(**kwargs)
    prefix = "net."
    state = {k[len(prefix):]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise CheckpointMismatchError(f"{path.name}: weights do not fit {cls.__name__}: "
                                      f"{first} ({path})") from None
    return net
