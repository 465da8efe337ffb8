"""The in-distribution test sessions of the shipped profiles have no weather that training
lacks: an ID test on an unseen weather measures a domain shift, not the paper's ID case."""

from __future__ import annotations

from fnmatch import fnmatch

import pytest
from helpers import compose_cfg

from ipr_exp.sim.config import SimConfig, session_weather


def _weathers(cfg, patterns: list[str]) -> set[str]:
    sim = SimConfig(weather=list(cfg.sim.weather))
    found = set()
    for env, count in cfg.sim.sessions.items():
        for i in range(int(count)):
            if any(fnmatch(f"{env}/s{i:03d}", p) for p in patterns):
                found.add(session_weather(sim, i))
    return found


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_id_test_weather_is_seen_in_training(profile: str) -> None:
    cfg = compose_cfg([f"profile={profile}"])
    splits = cfg.profile.sim_splits
    train, id_test = _weathers(cfg, list(splits.train)), _weathers(cfg, list(splits.id_test))
    assert id_test, "no ID test session matched"
    assert id_test <= train, f"ID test weather {id_test - train} is not in training {train}"


def test_the_check_sees_an_unseen_weather() -> None:
    cfg = compose_cfg(["profile=default", "sim.weather=[clear,wet,snow,leaves,fog]"])
    assert _weathers(cfg, ["city/s003"]) == {"leaves"}
    assert "leaves" not in _weathers(cfg, list(cfg.profile.sim_splits.train))
