"""The town: ground, blocks, buildings, street furniture, zebra crossings and a skyline.

Drawn from the map stream only, so every session of an environment drives through the same
town. Every side of every block is built up, also where the walk never drives: a street
seen to its end must show a town, not the edge of the world. Street furniture stands only
where the walk can drive past it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .materials import Palette
from .mjcf import MjcfBuilder
from .styles import STYLES, EnvStyle, grid_for

#: parked and moving cars draw their colour from these
CAR_COLOURS = [(0.7, 0.1, 0.1), (0.1, 0.2, 0.6), (0.8, 0.8, 0.8), (0.1, 0.1, 0.1),
               (0.5, 0.5, 0.55), (0.2, 0.4, 0.3)]


@dataclass(frozen=True)
class Town:
    """What the rest of the scene needs to know about the town that was built."""

    centre: float  # x = y of the street grid's centre
    half: float  # half the ground plane's side
    lamps: list[tuple[float, float, float]]  # street lamp heads (glare at night)


@dataclass(frozen=True)
class _Side:
    """One side of a block: its centre, outward normal and the direction along it."""

    index: int  # 0:+x, 1:+y, 2:-x, 3:-y
    ang: float
    cx: float
    cy: float
    fwd: np.ndarray
    tan: np.ndarray
    inner: float  # half the built-up length (block half-width less the sidewalk)


def build_town(b: MjcfBuilder, env: str, palette: Palette, *, textureless: bool,
               low_light: bool, rm: np.random.Generator) -> Town:
    """The whole map, in the order the map stream is drawn."""
    st = STYLES[env]
    pitch = st.pitch
    centre = (st.n - 1) / 2 * pitch
    half = st.ground_cells * pitch / 2
    b.geom("ground", "plane", (centre, centre, 0), (half, half, 1.0), mat="ground")
    lamps: list[tuple[float, float, float]] = []
    for bi in range(-1, st.n):
        for bj in range(-1, st.n):
            _block(b, env, st, palette, bi, bj, textureless=textureless, low_light=low_light,
                   rm=rm, lamps=lamps)
    if palette.repetitive:
        _zebra_crossings(b, env)
    _skyline(b, env, palette, centre, half)
    return Town(centre=centre, half=half, lamps=lamps)


def _block(b: MjcfBuilder, env: str, st: EnvStyle, palette: Palette, bi: int, bj: int, *,
           textureless: bool, low_light: bool, rm: np.random.Generator,
           lamps: list[tuple[float, float, float]]) -> None:
    """A raised sidewalk slab (with a lawn in Neighborhood), built up on all four sides."""
    pitch = st.pitch
    hb = st.block / 2
    cx, cy = (bi + 0.5) * pitch, (bj + 0.5) * pitch
    b.geom("blk", "box", (cx, cy, 0.075), (hb, hb, 0.075), mat="walk")
    inner = hb - st.sidewalk
    if env == "neighborhood":
        b.geom("lawn", "box", (cx, cy, 0.09), (inner, inner, 0.09), mat="lawn")
    for side in range(4):
        ang = side * np.pi / 2
        fwd = np.array([np.cos(ang), np.sin(ang)])  # outward normal of this side
        tan = np.array([-fwd[1], fwd[0]])
        sd = _Side(side, ang, cx, cy, fwd, tan, inner)
        _frontage(b, env, palette, sd, textureless=textureless, rm=rm)
        if _faces_road(bi, bj, side, st.n):
            _kerbside(b, env, palette, sd, hb, textureless=textureless, low_light=low_light,
                      rm=rm, lamps=lamps)


def _frontage(b: MjcfBuilder, env: str, palette: Palette, sd: _Side, *, textureless: bool,
              rm: np.random.Generator) -> None:
    """Buildings side by side along one block side: City towers flush with the sidewalk,
    Neighborhood gabled houses set back behind lawns and hedges."""
    cx, cy, fwd, tan, inner = sd.cx, sd.cy, sd.fwd, sd.tan, sd.inner
    pos_along = -inner
    while pos_along < inner - 6:
        if env == "city":
            w = float(rm.uniform(14, 24))
            depth = float(rm.uniform(10, 16))
            h = float(rm.uniform(12, 55))
            setback = 0.0
        else:
            w = float(rm.uniform(9, 13))
            depth = float(rm.uniform(8, 11))
            h = float(rm.uniform(3.5, 6.5))
            setback = float(rm.uniform(4, 7))
        w = min(w, inner - pos_along)
        mid = pos_along + w / 2
        c = np.array([cx, cy]) + fwd * (inner - setback - depth / 2) + tan * mid
        mat = _facade(palette, textureless, rm)
        hx, hy = (depth / 2, w / 2 - 0.3) if sd.index % 2 == 0 else (w / 2 - 0.3, depth / 2)
        b.geom("bld", "box", (c[0], c[1], h / 2), (hx, hy, h / 2), mat=mat)
        if env == "neighborhood":
            # gable roof: a box rotated 45 degrees about the ridge axis
            b.geom("roof", "box", (c[0], c[1], h), _roof_size(hx, hy), mat="roof",
                   euler=_roof_euler(hx, hy))
            if rm.random() < 0.3:  # hedge along the front lawn
                hc_pos = np.array([cx, cy]) + fwd * (inner - 0.6) + tan * mid
                hx2, hy2 = (0.4, w / 2 - 1) if sd.index % 2 == 0 else (w / 2 - 1, 0.4)
                b.geom("hedge", "box", (hc_pos[0], hc_pos[1], 0.6), (hx2, hy2, 0.5),
                       mat="leafy")
        pos_along += w


def _facade(palette: Palette, textureless: bool, rm: np.random.Generator) -> str:
    """A building's material: plain (textureless) 30 % of the time when that hard case is
    on, else louvred (repetitive) 25 % of the time when that one is, else a facade."""
    plain = textureless and rm.random() < 0.3
    louvred = bool(palette.repetitive) and not plain and rm.random() < 0.25
    if plain:
        return palette.plain[int(rm.integers(0, len(palette.plain)))]
    if louvred:
        return palette.repetitive[int(rm.integers(0, len(palette.repetitive)))]
    return palette.facades[int(rm.integers(0, len(palette.facades)))]


def _kerbside(b: MjcfBuilder, env: str, palette: Palette, sd: _Side, hb: float, *,
              textureless: bool, low_light: bool, rm: np.random.Generator,
              lamps: list[tuple[float, float, float]]) -> None:
    """Street furniture along the kerb of one side, and maybe a car parked beside it."""
    cx, cy, fwd, tan, inner = sd.cx, sd.cy, sd.fwd, sd.tan, sd.inner
    kerb = hb - 0.6
    # one street lamp per side, jittered about the middle
    a = float(rm.uniform(-3, 3))
    p = np.array([cx, cy]) + fwd * kerb + tan * a
    ph = 6.5 if env == "city" else 5.0
    b.geom("pole", "cylinder", (p[0], p[1], ph / 2), (0.09, ph / 2), mat="pole")
    arm = p + fwd * 1.2
    lamps.append((arm[0], arm[1], ph))
    if low_light:  # lamp heads matter only at night (glow, glare)
        b.geom("lamp", "box", (arm[0], arm[1], ph), (0.35, 0.35, 0.08), mat="lamp")
    if textureless:
        # uniformly painted street furniture close to the road (utility cabinets, concrete
        # barriers, garden walls): textureless obstacles in the obstacle detector's range
        for _ in range(int(rm.integers(0, 3))):
            a = float(rm.uniform(-inner + 2, inner - 2))
            p = np.array([cx, cy]) + fwd * (kerb - 0.5) + tan * a
            ln, ht = (float(rm.uniform(0.8, 3.0)), float(rm.uniform(0.8, 1.5)))
            hx, hy = (0.3, ln / 2) if sd.index % 2 == 0 else (ln / 2, 0.3)
            b.geom("plainobj", "box", (p[0], p[1], ht / 2), (hx, hy, ht / 2),
                   mat=palette.plain[int(rm.integers(0, len(palette.plain)))])
    # a sign post facing the traffic of this side
    a = float(rm.uniform(-inner + 3, inner - 3))
    p = np.array([cx, cy]) + fwd * (kerb - 0.2) + tan * a
    b.geom("spost", "cylinder", (p[0], p[1], 1.25), (0.04, 1.25), mat="pole")
    face = np.arctan2(tan[1], tan[0])
    b.geom("sign", "box", (p[0], p[1], 2.6), (0.03, 0.35, 0.35),
           mat=palette.signs[int(rm.integers(0, len(palette.signs)))], euler=(0, 0, face))
    n_trees = int(rm.integers(0, 2)) if env == "city" else int(rm.integers(1, 3))
    for _ in range(n_trees):
        a = float(rm.uniform(-inner + 2, inner - 2))
        back = 0.6 if env == "city" else 2.5
        p = np.array([cx, cy]) + fwd * (kerb - back) + tan * a
        th = float(rm.uniform(2.0, 3.5))
        b.geom("trunk", "cylinder", (p[0], p[1], th / 2), (0.15, th / 2), mat="trunk")
        cr = float(rm.uniform(1.5, 2.8))
        b.geom("canopy", "ellipsoid", (p[0], p[1], th + cr * 0.8), (cr, cr, cr * 0.9),
               mat="leafy")
    if rm.random() < 0.5:  # parked car on the road beside this kerb
        a = float(rm.uniform(-inner + 4, inner - 4))
        p = np.array([cx, cy]) + fwd * (hb + 1.1) + tan * a
        col = CAR_COLOURS[int(rm.integers(0, len(CAR_COLOURS)))]
        car(b, "pcar", p, sd.ang + np.pi / 2, col)


def _zebra_crossings(b: MjcfBuilder, env: str) -> None:
    """Zebra crossings on the approaches of every junction (a repetitive texture)."""
    st = STYLES[env]
    g = grid_for(env)
    for ni in range(st.n):
        for nj in range(st.n):
            node = g.node_xy(ni, nj)
            for k in range(4):
                ang = k * np.pi / 2
                d = np.array([np.cos(ang), np.sin(ang)])
                c = node + d * (st.road_w / 2 + 2.0)
                b.geom("zebra", "box", (c[0], c[1], 0.003),
                       (st.road_w / 2 - 0.3, 1.5, 0.003), mat="zebra",
                       euler=(0, 0, ang + np.pi / 2))


def _skyline(b: MjcfBuilder, env: str, palette: Palette, centre: float, half: float) -> None:
    """A skyline backdrop around the town, beyond the ground's edge, closing every view."""
    edge = half + 6.0
    sky_mat = palette.facades[0]
    for k in range(4):
        ang = k * np.pi / 2
        d = np.array([np.cos(ang), np.sin(ang)])
        c = np.array([centre, centre]) + d * edge
        hx, hy = (3.0, edge) if k % 2 == 0 else (edge, 3.0)
        sky_h = 20.0 if env == "city" else 5.0
        b.geom("skyline", "box", (c[0], c[1], sky_h), (hx, hy, sky_h), mat=sky_mat)


def car(b: MjcfBuilder, prefix: str, p: np.ndarray, yaw: float, col: tuple[float, ...], *,
        target: list[str] | None = None, tags: int = 0) -> None:
    """A car as body + cabin boxes (local x forward): two boxes are enough for the depth,
    occlusion and shadow a perception function sees at these resolutions."""
    c, s = np.cos(yaw), np.sin(yaw)
    b.geom(prefix, "box", (p[0], p[1], 0.55), (2.2, 0.9, 0.4), mat="carbody",
           rgba=(*(min(1.0, 1.2 * v) for v in col), 1), euler=(0, 0, yaw), tags=tags,
           target=target)
    off = np.array([-0.3 * c, -0.3 * s])
    b.geom(prefix, "box", (p[0] + off[0], p[1] + off[1], 1.2), (1.2, 0.8, 0.3),
           rgba=(0.15, 0.18, 0.22, 1), euler=(0, 0, yaw), tags=tags, target=target)


def _faces_road(bi: int, bj: int, side: int, n: int) -> bool:
    """Whether side (0:+x, 1:+y, 2:-x, 3:-y) of block (bi, bj) borders a road segment."""
    if side == 0:
        return 0 <= bi + 1 <= n - 1 and 0 <= bj <= n - 2
    if side == 1:
        return 0 <= bj + 1 <= n - 1 and 0 <= bi <= n - 2
    if side == 2:
        return 0 <= bi <= n - 1 and 0 <= bj <= n - 2
    return 0 <= bj <= n - 1 and 0 <= bi <= n - 2


def _roof_size(hx: float, hy: float) -> tuple[float, float, float]:
    """Half-sizes of the 45-degree box whose top edge is the ridge of a gable roof."""
    r = min(hx, hy) / np.sqrt(2) * 1.02
    return (max(hx, hy) + 0.2, r, r) if hx >= hy else (r, max(hx, hy) + 0.2, r)


def _roof_euler(hx: float, hy: float) -> tuple[float, float, float]:
    """Roll the roof box about the building's long axis."""
    return (np.pi / 4, 0.0, 0.0) if hx >= hy else (0.0, np.pi / 4, 0.0)
