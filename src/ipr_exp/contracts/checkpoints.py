"""Loading our Lightning checkpoints into plain nets, refusing another architecture.

Every learned part's Lightning module saves the architecture (the dotted path of the
net's class, from its config ``_target_``) and its constructor arguments as
hyper-parameters; :func:`load_net_checkpoint` rebuilds the net from them and says clearly
when a checkpoint holds something other than what config asks for.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch import nn

from ipr_exp.components import import_object
from ipr_exp.safe_files import load_torch


class CheckpointMismatchError(ValueError):
    """A checkpoint that was written by another architecture or configuration."""



#: the bare class names older checkpoints stored, before the dotted path
BARE_NAMES = {"GANetLike": "ipr_exp.perception.stereo_net.GANetLike",
              "PixelIntrospectionNet": "ipr_exp.introspection.pixel_net.PixelIntrospectionNet"}


def checkpoint_class(arch: str | None, expected: type[nn.Module] | None,
                     path: Path) -> type[nn.Module]:
    """The net class a checkpoint's ``architecture`` names: a dotted path (what our
    modules store: the config's ``_target_``) or a bare class name of older checkpoints."""
    target = BARE_NAMES.get(arch, arch) if arch else None
    cls = None
    if target and "." in target:
        try:
            cls = import_object(target)
        except Exception:  # noqa: BLE001 (hydra wraps import errors in several types)
            cls = None
    if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
        want = f"a {expected.__name__}" if expected is not None else "an ipr_exp net"
        raise CheckpointMismatchError(f"{path.name}: checkpoint holds a "
                                      f"{arch or 'non-ipr_exp'} model, not {want} ({path})")
    return cls


def load_net_checkpoint(path: Path, cls: type[nn.Module] | str | None = None,
                        expected: dict[str, Any] | None = None,
                        key: str = "net_kwargs") -> nn.Module:
    """Build the net a Lightning checkpoint written by our modules holds, checking that it
    is the architecture (``cls``: a class or a ``_target_`` path; None: whatever the
    checkpoint names) and constructor arguments (``expected``) that config asks for."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    want = import_object(cls) if isinstance(cls, str) else cls
    ckpt = load_torch(path, "checkpoint")
    hp = ckpt.get("hyper_parameters", {}) if isinstance(ckpt, dict) else {}
    arch = hp.get("architecture")
    net_cls = checkpoint_class(arch, want, path)
    if want is not None and net_cls is not want:
        raise CheckpointMismatchError(
            f"{path.name}: checkpoint holds a {net_cls.__name__} model, not a "
            f"{want.__name__} ({path})")
    kwargs = dict(hp.get(key, {}))
    if expected is not None:
        diff = {k: (kwargs.get(k), v) for k, v in expected.items() if kwargs.get(k) != v}
        if diff:
            text = ", ".join(f"{k}: checkpoint {a!r} vs config {b!r}"
                             for k, (a, b) in sorted(diff.items()))
            raise CheckpointMismatchError(
                f"{path.name}: checkpoint was trained with another configuration ({text}); "
                f"delete it or match the config ({path})")
    net = net_cls(**kwargs)
    prefix = "net."
    state = {k[len(prefix):]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise CheckpointMismatchError(f"{path.name}: weights do not fit {net_cls.__name__}: "
                                      f"{first} ({path})") from None
    return net
