"""Which sessions a part's conformal bounds are calibrated on: those the simulate stage
renders for it (``sim/presets.py``), or a user's held-out sessions."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from ipr_exp.data.sequence import Sequence
from ipr_exp.data.splits import resolve_held_out
from ipr_exp.sim.presets import calibration_root

log = logging.getLogger(__name__)


def conformal_sessions(cfg: DictConfig, part: str) -> list[Sequence]:
    """The simulator's calibration sessions (sim/presets.py), or the held-out sessions a
    user's dataset names in ``<part>.conformal.patterns``; none when switched off or when
    a user's dataset names none (logged: the part then writes no conformal table)."""
    node = cfg[part].get("conformal")
    if not node or not node.enabled:
        return []
    root = calibration_root(cfg, part)
    if root is not None and not root.is_dir():
        log.warning("%s: the conformal calibration sessions are not rendered (%s; the "
                    "simulate stage renders them): no conformal bounds", part, root)
        return []
    if root is not None:
        return resolve_held_out(cfg.dataset, ["city/*"], f"{part} conformal calibration", root)
    if not node.get("patterns"):
        log.info("%s: no conformal calibration sessions (%s.conformal.patterns is empty): "
                 "no conformal bounds", part, part)
        return []
    return resolve_held_out(cfg.dataset, list(node.patterns), f"{part} conformal calibration")
