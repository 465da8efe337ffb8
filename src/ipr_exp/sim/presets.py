"""IV-SLAM's extra simulated data, rendered by the ``simulate`` stage next to the main
dataset, so every stage after it only reads data (and DVC sees one stage that owns every
rendered folder):

- the easy preset: clear weather, no hard cases, no fast turns (KITTI's role);
- the SLAM test bed: more, longer challenging sessions of the test environments, for
  SLAM only (no IVOA or stereo-net work), so failures and MDBF can be counted.

The test bed's rule was fixed before any IV-SLAM result on it was read: the main
simulator config unchanged (its hard cases and its weather and lighting cycle: the
profile's ``sim.weather`` list cycled per environment, every second session at night and
with fast turns), ``ivslam.testbed.sessions`` sessions per test environment of
``ivslam.testbed.frames_per_session`` frames, drawn from their own seed stream
(seed + 2000), so no session is a training, tuning or earlier test session. Its size is
set from distance alone, before any SLAM ran on it (at profile=default 8 x 350 frames drew
1.21 km, under the 1.5 km aimed at, so it became 8 x 450); the sessions are never re-drawn
or changed after a SLAM result on them was read.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ipr_exp.sim.config import HardCasesConfig, SimConfig

#: the easy preset's sessions draw from their own seed stream
EASY_SEED_OFFSET = 1000
#: the SLAM test bed's sessions draw from theirs
TESTBED_SEED_OFFSET = 2000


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


def testbed_root(cfg: DictConfig) -> Path | None:
    """Where the SLAM test bed lives, or None when it is off or no part asks for it."""
    parts = {str(p) for p in cfg.experiment.parts}
    tb = cfg.ivslam.get("testbed") if "ivslam" in parts else None
    if not cfg.dataset.generate or not tb or not tb.enabled:
        return None
    from ipr_exp.sim.generator import dataset_folder

    seed = int(cfg.seed) + TESTBED_SEED_OFFSET
    sim = testbed_preset(OmegaConf.to_object(cfg.sim), dict(tb.sessions),
                         int(tb.frames_per_session))
    return Path(cfg.paths.sim_dir) / str(cfg.profile.name) / dataset_folder(
        sim, seed, "testbed-")


def testbed_preset(sim: SimConfig, sessions: dict[str, int], frames: int) -> SimConfig:
    """The main simulator config with the test bed's session counts and lengths."""
    return dataclasses.replace(sim, sessions={str(k): int(v) for k, v in sessions.items()},
                               frames_per_session=int(frames))


def render_testbed(cfg: DictConfig) -> Path | None:
    """Render (or resume) the SLAM test bed when IV-SLAM asks for it; return its root."""
    root = testbed_root(cfg)
    if root is None:
        return None
    from ipr_exp.sim.generator import generate_dataset  # MuJoCo only when rendering

    tb = cfg.ivslam.testbed
    generate_dataset(testbed_preset(OmegaConf.to_object(cfg.sim), dict(tb.sessions),
                                    int(tb.frames_per_session)), root,
                     seed=int(cfg.seed) + TESTBED_SEED_OFFSET)
    return root


#: the conformal calibration sessions draw from theirs
CALIBRATION_SEED_OFFSET = 3000


#: the parts whose conformal bounds are calibrated on these sessions
CALIBRATION_PARTS = ("stereo_uncertainty", "ivoa")


def calibration_root(cfg: DictConfig, part: str) -> Path | None:
    """Where ``part``'s conformal calibration sessions live, or None when it does not ask.

    Their rule, fixed before any conformal result was read: the main simulator config
    (hard cases, weather and lighting cycle) with ``<part>.conformal.sessions`` City
    sessions from their own seed stream (seed + 3000), so they are held out of every fit
    and exchangeable with a City session drawn at random (the ID test's environment); the
    default profile's 6 are one per entry of its weather cycle. Parts asking for the same
    number share one folder."""
    parts = {str(p) for p in cfg.experiment.parts}
    node = cfg[part].get("conformal") if part in parts and cfg.get(part) else None
    if not cfg.dataset.generate or not node or not node.enabled:
        return None
    from ipr_exp.sim.generator import dataset_folder

    seed = int(cfg.seed) + CALIBRATION_SEED_OFFSET
    sim = calibration_preset(OmegaConf.to_object(cfg.sim), int(node.sessions))
    return Path(cfg.paths.sim_dir) / str(cfg.profile.name) / dataset_folder(sim, seed, "calib-")


def calibration_preset(sim: SimConfig, sessions: int) -> SimConfig:
    """The main simulator config with City sessions only."""
    return dataclasses.replace(sim, sessions={"city": int(sessions), "neighborhood": 0})


def render_calibration(cfg: DictConfig) -> list[Path]:
    """Render (or resume) every part's conformal calibration sessions; return the roots."""
    roots: list[Path] = []
    for part in CALIBRATION_PARTS:
        root = calibration_root(cfg, part)
        if root is None or root in roots:
            continue
        from ipr_exp.sim.generator import generate_dataset  # MuJoCo only when rendering

        generate_dataset(calibration_preset(OmegaConf.to_object(cfg.sim),
                                            int(cfg[part].conformal.sessions)), root,
                         seed=int(cfg.seed) + CALIBRATION_SEED_OFFSET)
        roots.append(root)
    return roots

