"""The in-distribution test sessions of the shipped profiles have no weather, and no
weather-and-lighting pair, that training lacks: an ID test on unseen conditions measures a
domain shift, not the paper's ID case."""

from __future__ import annotations

from fnmatch import fnmatch

import pytest
from helpers import compose_cfg
from omegaconf import OmegaConf

from ipr_exp.sim.config import SimConfig, is_low_light_session, session_weather


def _conditions(cfg, patterns: list[str]) -> set[tuple[str, bool]]:
    """(weather, night) of every session matching ``patterns``."""
    sim = OmegaConf.to_object(cfg.sim)
    assert isinstance(sim, SimConfig)
    found = set()
    for env, count in cfg.sim.sessions.items():
        for i in range(int(count)):
            if any(fnmatch(f"{env}/s{i:03d}", p) for p in patterns):
                found.add((session_weather(sim, i), is_low_light_session(sim, i)))
    return found


def _weathers(cfg, patterns: list[str]) -> set[str]:
    return {w for w, _ in _conditions(cfg, patterns)}


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_id_test_weather_is_seen_in_training(profile: str) -> None:
    cfg = compose_cfg([f"profile={profile}"])
    splits = cfg.profile.sim_splits
    train, id_test = _weathers(cfg, list(splits.train)), _weathers(cfg, list(splits.id_test))
    assert id_test, "no ID test session matched"
    assert id_test <= train, f"ID test weather {id_test - train} is not in training {train}"


def test_default_id_test_weather_and_lighting_are_seen_together_in_training() -> None:
    """profile=default: the night-and-snow ID session's missed obstacles are near-black,
    unlike any other night session's, so training holds a night-and-snow session too."""
    cfg = compose_cfg(["profile=default"])
    splits = cfg.profile.sim_splits
    train = _conditions(cfg, list(splits.train))
    id_test = _conditions(cfg, list(splits.id_test))
    assert ("snow", True) in id_test
    assert id_test <= train, f"ID test conditions {id_test - train} are not in training"


def test_the_check_sees_an_unseen_weather() -> None:
    cfg = compose_cfg(["profile=default", "sim.weather=[clear,wet,snow,leaves,fog,snow]"])
    assert _weathers(cfg, ["city/s003"]) == {"leaves"}
    assert "leaves" not in _weathers(cfg, list(cfg.profile.sim_splits.train))


def test_the_check_sees_an_unseen_weather_and_lighting_pair() -> None:
    """The split before s005 joined training: night-and-snow only in the ID test."""
    cfg = compose_cfg(["profile=default",
                       "profile.sim_splits.train=[city/s000,city/s001,city/s002,city/s004]"])
    train = _conditions(cfg, list(cfg.profile.sim_splits.train))
    assert ("snow", True) not in train and ("snow", False) in train
