"""Per-session dressing along the route: moving cars and pedestrians, banners, puddles and
snow or leaf patches.

Drawn from the session stream only, placed relative to the session's route, so these hard
cases vary between sessions of the same town and always appear where the rig will see them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mjcf import MjcfBuilder, mocap_body
from .styles import EnvStyle
from .tags import BIT
from .town import CAR_COLOURS, car
from .trajectory import Route


@dataclass
class Actor:
    """A mocap-driven moving object following the route (lead/oncoming car, pedestrian)."""

    body: str
    kind: str  # "lead", "oncoming", "ped"
    lateral: float  # metres left of the driven lane centre
    s0: float
    speed: float
    half: tuple[float, float, float]  # box approximation for shadow tagging
    z: float  # height of the box centre


@dataclass
class Banner:
    """A swinging banner over the road whose shadow moves across the street."""

    body: str
    s: float
    height: float
    amp: float
    omega: float
    phase: float
    half: tuple[float, float, float]


def dynamic_actors(b: MjcfBuilder, st: EnvStyle, length: float, rs: np.random.Generator,
                   bodies: list[str]) -> list[Actor]:
    """A lead car, two oncoming cars and six pedestrians on the sidewalks, as mocap bodies
    (appended to `bodies`): the session moves them, so they are dynamic objects for F."""
    dyn_bit = BIT["dynamic_objects"]
    actors: list[Actor] = []
    for k, (kind, lateral, s0, speed) in enumerate(
            [("lead", 0.0, 14.0, 0.0), ("oncoming", 2 * st.lane_offset, 60.0, 6.0),
             ("oncoming", 2 * st.lane_offset, 140.0, 5.0)]):
        body = f"dyn_car{k}"
        col = CAR_COLOURS[int(rs.integers(0, len(CAR_COLOURS)))]
        geoms: list[str] = []
        car(b, f"dyncar{k}_", np.zeros(2), 0.0, col, target=geoms, tags=dyn_bit)
        bodies.append(mocap_body(body, geoms))
        actors.append(Actor(body, kind, lateral, s0 + float(rs.uniform(0, 6)), speed,
                            (2.2, 0.9, 0.7), 0.75))
    n_peds = 6
    for k in range(n_peds):
        body = f"dyn_ped{k}"
        col = tuple(float(c) for c in rs.uniform(0.1, 0.9, 3))
        geoms = []
        b.geom(f"ped{k}_", "capsule", (0, 0, 0.85), (0.22, 0.5), rgba=(*col, 1), tags=dyn_bit,
               target=geoms)
        b.geom(f"ped{k}_", "sphere", (0, 0, 1.62), (0.13,), rgba=(0.85, 0.7, 0.55, 1),
               tags=dyn_bit, target=geoms)
        bodies.append(mocap_body(body, geoms))
        lateral = -(st.road_w / 2 - st.lane_offset + 1.2) if k % 2 == 0 else \
            (st.road_w / 2 + st.lane_offset + 1.2)
        actors.append(Actor(body, "ped", lateral, 12.0 + k * length / n_peds * 0.5,
                            float(rs.uniform(0.8, 1.6)) * (1 if k % 3 else -1),
                            (0.25, 0.25, 0.9), 0.9))
    return actors


def banners(b: MjcfBuilder, length: float, rs: np.random.Generator,
            bodies: list[str]) -> list[Banner]:
    """Banners every 25-45 m of the route, as mocap bodies (appended to `bodies`): they
    swing, so their shadows are moving shadows on the road."""
    out: list[Banner] = []
    s = 30.0
    k = 0
    while s < length:
        body = f"banner{k}"
        geoms: list[str] = []
        col = tuple(float(c) for c in rs.uniform(0.2, 0.9, 3))
        b.geom(f"banner{k}_", "box", (0, 0, 0), (0.05, 1.6, 0.7), rgba=(*col, 1), target=geoms)
        bodies.append(mocap_body(body, geoms))
        out.append(Banner(body, s, 5.5 + float(rs.uniform(0, 1.5)),
                          float(rs.uniform(1.5, 3.0)), float(rs.uniform(0.8, 1.6)),
                          float(rs.uniform(0, 2 * np.pi)), (0.05, 1.6, 0.7)))
        s += float(rs.uniform(25, 45))
        k += 1
    return out


def puddles(b: MjcfBuilder, route: Route, wet: bool,
            rs: np.random.Generator) -> list[tuple[str, float, float]]:
    """Puddles spread along the driven lane (more when wet); returns (geom, x, y) of each so
    the session can give the nearest ones the mirror material."""
    length = route.length
    out: list[tuple[str, float, float]] = []
    n_p = max(4, int(length / (12 if wet else 30)))
    for k in range(n_p):
        s = 8.0 + k * (length - 8.0) / n_p + float(rs.uniform(0, 4))
        xy, yaw = route.point_at(s, float(rs.uniform(-1.2, 1.2)))
        name = b.geom("puddle", "box", (xy[0], xy[1], 0.004),
                      (float(rs.uniform(0.8, 2.0)), float(rs.uniform(0.5, 1.2)), 0.004),
                      mat="puddle", euler=(0, 0, float(yaw) + float(rs.uniform(-0.5, 0.5))),
                      reflective=True)
        out.append((name, float(xy[0]), float(xy[1])))
    return out


def weather_patches(b: MjcfBuilder, st: EnvStyle, route: Route, weather: str,
                    rs: np.random.Generator) -> None:
    """Snow or leaf patches (material named after the weather) about one per 10 m of route,
    on the road and the sidewalks on either side."""
    length = route.length
    for _ in range(int(length / 10)):
        s = float(rs.uniform(0, length))
        lat = float(rs.uniform(-st.road_w, st.road_w * 0.6))
        xy, yaw = route.point_at(s, lat)
        r = float(rs.uniform(0.6, 2.5))
        b.geom(weather, "box", (xy[0], xy[1], 0.006 if abs(lat) < st.road_w / 2 + 1 else 0.16),
               (r, r * float(rs.uniform(0.4, 1.0)), 0.005), mat=weather,
               euler=(0, 0, float(rs.uniform(0, np.pi))))
