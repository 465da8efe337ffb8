"""Procedural street scenes as MJCF: a per-environment map plus per-session dressing.

The map (streets, blocks, buildings, trees, poles, parked cars) depends on (seed,
environment) only, so all sessions of an environment drive through the same town. Weather
patches, puddles, moving actors, banners, lights and the rig depend on the session too.

The scene is written as MJCF text, deliberately not through MuJoCo's ``MjSpec``: element
order and defaults would change the compiled model and so the rendered bytes, and the
committed stereo weights and results are matched to the rendered dataset. The pieces are
built in a fixed order (materials, town, dressing, lights, rig) because geom names carry
one running counter and the map and session streams are drawn in that order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import dressing
from .config import SimConfig
from .dressing import Actor, Banner
from .lighting import Lighting, lighting, sun_direction
from .materials import add_materials
from .mjcf import MjcfBuilder
from .rig import rig_xml
from .styles import STYLES
from .town import build_town
from .trajectory import Route

EXTENT = 100.0  # model extent (m) that fog / clip / shadow fractions refer to


@dataclass
class SceneSpec:
    """Everything the renderer and tagger need to know about one session's scene."""

    xml: str
    assets: dict[str, bytes]
    geom_tags: dict[str, int] = field(default_factory=dict)
    geom_albedo: dict[str, float] = field(default_factory=dict)
    reflective: set[str] = field(default_factory=set)
    puddles: list[tuple[str, float, float]] = field(default_factory=list)  # name, x, y
    actors: list[Actor] = field(default_factory=list)
    banners: list[Banner] = field(default_factory=list)
    lamps: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sun_dir: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    low_light: bool = False
    fog: bool = False
    weather: str = "clear"


def build_scene(cfg: SimConfig, env: str, seed: int, session: int, route: Route,
                weather: str, low_light: bool, rngs: dict[str, np.random.Generator]) -> SceneSpec:
    """Build the MJCF of one session. `rngs['map']` must depend on (seed, env) only."""
    if env not in STYLES:
        raise ValueError(f"unknown environment {env!r}; expected one of {tuple(STYLES)}")
    hc = cfg.hard_cases
    st = STYLES[env]
    rm, rs = rngs["map"], rngs["session"]
    b = MjcfBuilder()
    palette = add_materials(b, cfg, env, weather, low_light, rm, rs)
    town = build_town(b, env, palette, textureless=hc.textureless_walls, low_light=low_light,
                      rm=rm)
    bodies: list[str] = []
    actors = dressing.dynamic_actors(b, st, route.length, rs, bodies) if hc.dynamic_objects \
        else []
    banners = dressing.banners(b, route.length, rs, bodies) if hc.moving_shadows else []
    puddles = dressing.puddles(b, route, weather == "wet", rs) if hc.puddles else []
    if weather in ("snow", "leaves"):
        dressing.weather_patches(b, st, route, weather, rs)
    light = lighting(env, weather, low_light,
                     sun_direction(hc.glare, float(route.yaw[0]), rm, rs))
    rig = rig_xml(cfg, own_shadow=hc.own_shadow, low_light=low_light, builder=b)
    xml = _document(cfg, f"{env}_s{session:03d}", town.centre, light, b, bodies, rig)
    return SceneSpec(xml=xml, assets=b.assets, geom_tags=b.spec_tags, geom_albedo=b.spec_albedo,
                     reflective=b.spec_refl, puddles=puddles, actors=actors, banners=banners,
                     lamps=np.asarray(town.lamps, float).reshape(-1, 3), sun_dir=light.sun_dir,
                     low_light=low_light, fog=light.fog, weather=weather)


def _document(cfg: SimConfig, model: str, centre: float, light: Lighting, b: MjcfBuilder,
              bodies: list[str], rig: str) -> str:
    """The MJCF document: the offscreen buffer fits both the stereo cameras and the
    supervisory sensor, and fog / clip fractions refer to EXTENT."""
    offw = max(cfg.width, cfg.supervisory.width)
    offh = max(cfg.height, cfg.supervisory.height)
    sky, fogstart, fogend = light.sky, light.fogstart, light.fogend
    return f"""<mujoco model="{model}">
<compiler texturedir="."/>
<statistic extent="{EXTENT}" center="{centre:.2f} {centre:.2f} 0"/>
<visual>
  <global offwidth="{offw}" offheight="{offh}" fovy="{cfg.fovy_deg}"/>
  <quality shadowsize="{cfg.shadow_size}" offsamples="{cfg.msaa_samples}" numslices="12"
           numstacks="6" numquads="1"/>
  <map znear="0.001" zfar="8" fogstart="{fogstart}" fogend="{fogend}" shadowclip="0.5" haze="0.3"/>
  {light.headlight}
  <rgba fog="{light.fog_rgba}" haze="{light.fog_rgba}"/>
</visual>
<asset>
  <texture name="sky" type="skybox" builtin="gradient" rgb1="{sky[0]}" rgb2="{sky[1]}"
           width="256" height="256"/>
  {"".join(b.tex)}
  {"".join(b.mat)}
</asset>
<worldbody>
  <body name="sunrig" mocap="true">{light.sun_light}</body>
  {"".join(b.world)}
  {"".join(bodies)}
  {rig}
</worldbody>
</mujoco>"""
