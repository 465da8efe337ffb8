"""The easy preset: clear weather, no hard cases, no fast turns (KITTI's role for IV-SLAM).

Rendered by the ``simulate`` stage next to the main dataset, so every stage after it only
reads data (and DVC sees one stage that owns every rendered folder).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ipr_exp.sim.config import HardCasesConfig, SimConfig

#: the easy preset's sessions draw from their own seed stream
EASY_SEED_OFFSET = 1000


def easy_root(cfg: DictConfig) -> Path | None:
    """Where the easy preset lives, or None when no part asks for it."""
    parts = {str(p) for p in cfg.experiment.parts}
    if "ivslam" not in parts or not cfg.dataset.generate:
        return None
    if not cfg.ivslam.get("easy") or not cfg.ivslam.easy.enabled:
        return None
    from ipr_exp.sim.generator import dataset_folder

    seed = int(cfg.seed) + EASY_SEED_OFFSET
    sim = easy_preset(OmegaConf.to_object(cfg.sim), int(cfg.ivslam.easy.sessions))
    return Path(cfg.paths.sim_dir) / str(cfg.profile.name) / dataset_folder(sim, seed, "easy-")


def easy_preset(sim: SimConfig, sessions: int) -> SimConfig:
    """The main simulator config with every difficulty switched off, City only."""
    off = {f.name: False for f in dataclasses.fields(HardCasesConfig)}
    return dataclasses.replace(sim, weather=["clear"], fast_turn_every=0,
                               hard_cases=HardCasesConfig(**off),
                               sessions={"city": int(sessions), "neighborhood": 0})


def render_easy_preset(cfg: DictConfig) -> Path | None:
    """Render (or resume) the easy preset when a part needs it; return its root."""
    root = easy_root(cfg)
    if root is None:
        return None
    from ipr_exp.sim.generator import generate_dataset  # MuJoCo only when rendering

    sim = OmegaConf.to_object(cfg.sim)
    generate_dataset(easy_preset(sim, int(cfg.ivslam.easy.sessions)), root,
                     seed=int(cfg.seed) + EASY_SEED_OFFSET)
    return root
