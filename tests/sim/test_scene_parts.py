"""Each scene builder writes the bodies it is responsible for, and only those."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ipr_exp.sim.materials import add_materials
from ipr_exp.sim.mjcf import MjcfBuilder
from ipr_exp.sim.scene import SceneSpec, build_scene
from ipr_exp.sim.session import _MAP, _SESSION, plan_session, rng_for
from ipr_exp.sim.tags import BIT
from ipr_exp.sim.town import build_town

from .conftest import no_hard_cases, tiny_config

_TOWN = {"ground", "blk", "lawn", "bld", "roof", "hedge", "pole", "lamp", "plainobj", "spost",
         "sign", "trunk", "canopy", "pcar", "zebra", "skyline"}


def _scene(cfg, env: str, index: int, weather: str, low_light: bool, seed: int = 5) -> SceneSpec:
    plan = plan_session(cfg, env, index, seed)
    rngs = {"map": rng_for(seed, env, -1, -1, _MAP),
            "session": rng_for(seed, env, index, -1, _SESSION)}
    return build_scene(cfg, env, seed, index, plan.route, weather, low_light, rngs)


def _prefix(name: str) -> str:
    return name.rstrip("0123456789")


def test_town_depends_on_the_map_stream_only():
    cfg = tiny_config()
    worlds = []
    for session, weather in ((0, "clear"), (3, "wet")):
        b = MjcfBuilder()
        rm = rng_for(5, "neighborhood", -1, -1, _MAP)
        rs = rng_for(5, "neighborhood", session, -1, _SESSION)
        palette = add_materials(b, cfg, "neighborhood", weather, False, rm, rs)
        build_town(b, "neighborhood", palette, textureless=True, low_light=False, rm=rm)
        worlds.append(b.world)
    assert worlds[0] == worlds[1]
    names = {_prefix(ET.fromstring(g).get("name")) for g in worlds[0]}
    assert names <= _TOWN and {"lawn", "roof", "zebra", "skyline"} <= names


def test_lamp_heads_only_at_night():
    cfg = tiny_config()
    day, night = (_scene(cfg, "city", 0, "clear", ll) for ll in (False, True))
    assert len(day.lamps) == len(night.lamps) > 0
    heads = [g for g in ET.fromstring(night.xml).iter("geom") if _prefix(g.get("name")) == "lamp"]
    assert len(heads) == len(night.lamps)
    assert not [g for g in ET.fromstring(day.xml).iter("geom") if _prefix(g.get("name")) == "lamp"]


def test_session_dressing_is_mocap_and_tagged():
    spec = _scene(tiny_config(), "city", 1, "snow", True)
    root = ET.fromstring(spec.xml)
    bodies = {b.get("name"): b for b in root.iter("body")}
    assert all(bodies[n].get("mocap") == "true" for n in bodies)
    assert {"sunrig", "rig"} <= set(bodies)
    assert [a.kind for a in spec.actors].count("ped") == 6
    for a in spec.actors:
        geoms = [g.get("name") for g in bodies[a.body].iter("geom")]
        assert geoms and all(spec.geom_tags[g] & BIT["dynamic_objects"] for g in geoms)
    assert spec.banners and all(bn.body in bodies for bn in spec.banners)
    assert spec.puddles
    for name, _, _ in spec.puddles:
        assert spec.geom_tags[name] & BIT["puddles"] and name in spec.reflective
    snow = [g for g in root.iter("geom") if g.get("material") == "snow"]
    assert snow and all(_prefix(g.get("name")) == "snow" for g in snow)
    assert np.allclose(np.linalg.norm(spec.sun_dir), 1.0) and spec.fog


def test_hard_cases_off_build_nothing_of_theirs():
    spec = _scene(tiny_config(hard_cases=no_hard_cases()), "city", 0, "clear", False)
    root = ET.fromstring(spec.xml)
    assert {b.get("name") for b in root.iter("body")} == {"sunrig", "rig"}
    names = {_prefix(g.get("name")) for g in root.iter("geom")}
    assert not names & {"zebra", "plainobj", "puddle", "robot"}
    assert not spec.geom_tags and not spec.actors and not spec.banners and not spec.puddles
