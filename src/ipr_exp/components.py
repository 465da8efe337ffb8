"""Components from config: a node's ``_target_`` names the class, the rest its arguments.

Nets are built in Lightning modules and rebuilt from checkpoints, so their class is
needed apart from its arguments (``hydra.utils.instantiate`` would build it at once); a
checkpoint stores the dotted path, which is what makes ``_target_`` on the command line
reach the net that is trained and later loaded.
"""

from __future__ import annotations

from typing import Any

from hydra.utils import get_object
from omegaconf import DictConfig, OmegaConf


def component_kwargs(node: DictConfig | dict[str, Any]) -> dict[str, Any]:
    """A component's constructor arguments: its keys without ``_target_`` and the like."""
    data = (OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig)
            else dict(node))
    return {k: v for k, v in data.items() if not str(k).startswith("_")}


def dotted_path(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def import_object(path: str) -> Any:
    """The class or function a dotted path names (``module.Class`` or ``module.fn``)."""
    return get_object(path)
