"""Shared tiny configurations: small images and few frames keep tests/sim fast."""

from __future__ import annotations

import pytest

import ipr_exp.sim  # noqa: F401  (sets MUJOCO_GL=egl before mujoco is imported)
from ipr_exp.sim.config import HardCasesConfig, SimConfig


def tiny_config(**kw) -> SimConfig:
    base = dict(width=96, height=72, frames_per_session=6, sessions={"city": 2, "neighborhood": 1},
                workers=1, shadow_size=512)
    base.update(kw)
    cfg = SimConfig(**base)
    cfg.supervisory.width, cfg.supervisory.height = 80, 60
    return cfg


def no_hard_cases() -> HardCasesConfig:
    return HardCasesConfig(**{k: False for k in HardCasesConfig.__dataclass_fields__})


@pytest.fixture(scope="module")
def clean_sim():
    """A day city session with view-dependent effects off (for geometry tests)."""
    from ipr_exp.sim.session import SessionSim

    hc = no_hard_cases()
    hc.repetitive_textures = True  # texture helps the photometric test
    hc.dynamic_objects = True  # a lead car to project
    cfg = tiny_config(hard_cases=hc, weather=["clear"])
    sim = SessionSim(cfg, "city", 0, seed=3)
    yield sim
    sim.close()
