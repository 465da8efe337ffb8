"""Procedural street scenes as MJCF: a per-environment map plus per-session dressing.

The map (streets, blocks, buildings, trees, poles, parked cars) depends on (seed,
environment) only, so all sessions of an environment drive through the same town. Weather
patches, puddles, moving actors, banners, lights and the rig depend on the session too.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from . import textures as tx
from .config import SimConfig
from .rig import rig_xml
from .tags import BIT
from .trajectory import GridSpec, Route

EXTENT = 100.0  # model extent (m) that fog / clip / shadow fractions refer to


@dataclass(frozen=True)
class EnvStyle:
    """Layout and palette of one environment."""

    n: int
    block: float
    road_w: float
    lane_offset: float
    sidewalk: float
    asphalt_tone: float


STYLES = {
    "city": EnvStyle(n=4, block=44.0, road_w=12.0, lane_offset=1.5, sidewalk=4.0,
                     asphalt_tone=0.30),
    "neighborhood": EnvStyle(n=4, block=38.0, road_w=9.0, lane_offset=1.5, sidewalk=2.0,
                             asphalt_tone=0.36),
}


def grid_for(env: str) -> GridSpec:
    st = STYLES[env]
    return GridSpec(n=st.n, pitch=st.block + st.road_w, road_w=st.road_w,
                    lane_offset=st.lane_offset)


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


class _Builder:
    def __init__(self) -> None:
        self.assets: dict[str, bytes] = {}
        self.tex: list[str] = []
        self.mat: list[str] = []
        self.mat_albedo: dict[str, float] = {}
        self.mat_refl: set[str] = set()
        self.mat_tags: dict[str, int] = {}
        self.world: list[str] = []
        self.spec_tags: dict[str, int] = {}
        self.spec_albedo: dict[str, float] = {}
        self.spec_refl: set[str] = set()
        self.k = 0

    def texture(self, name: str, img: np.ndarray) -> None:
        self.texture_png(name, tx.encode_png(img), float(img.mean() / 255.0))

    def texture_png(self, name: str, png: bytes, mean: float) -> None:
        self.assets[f"{name}.png"] = png
        self.tex.append(f'<texture name="{name}" type="2d" file="{name}.png"/>')
        self._tex_mean = getattr(self, "_tex_mean", {})
        self._tex_mean[name] = mean

    def material(self, name: str, *, texture: str | None = None, rgba=(1, 1, 1, 1),
                 repeat: tuple[float, float] | None = None, uniform: bool = False,
                 reflectance: float = 0.0, emission: float = 0.0, specular: float = 0.2,
                 shininess: float = 0.3, tags: int = 0) -> str:
        attrs = [f'name="{name}"', f'rgba="{" ".join(f"{c:.3f}" for c in rgba)}"',
                 f'reflectance="{reflectance}"', f'emission="{emission}"',
                 f'specular="{specular}"', f'shininess="{shininess}"']
        alb = float(np.mean(rgba[:3]))
        if texture is not None:
            attrs.append(f'texture="{texture}"')
            alb *= self._tex_mean[texture]
            if repeat is not None:
                attrs.append(f'texrepeat="{repeat[0]:.4f} {repeat[1]:.4f}"')
            if uniform:
                attrs.append('texuniform="true"')
        self.mat.append(f"<material {' '.join(attrs)}/>")
        self.mat_albedo[name] = alb
        if reflectance > 0:
            self.mat_refl.add(name)
        self.mat_tags[name] = tags
        return name

    def geom(self, prefix: str, gtype: str, pos, size, *, mat: str | None = None,
             rgba=None, euler=None, tags: int = 0, albedo: float | None = None,
             reflective: bool = False, target: list[str] | None = None) -> str:
        name = f"{prefix}{self.k}"
        self.k += 1
        a = [f'name="{name}"', f'type="{gtype}"', f'pos="{pos[0]:.3f} {pos[1]:.3f} {pos[2]:.3f}"',
             f'size="{" ".join(f"{s:.3f}" for s in size)}"', 'contype="0" conaffinity="0"']
        if mat is not None:
            a.append(f'material="{mat}"')
            tags |= self.mat_tags[mat]
            albedo = self.mat_albedo[mat] if albedo is None else albedo
            reflective = reflective or mat in self.mat_refl
        if rgba is not None:
            a.append(f'rgba="{" ".join(f"{c:.3f}" for c in rgba)}"')
            if albedo is None:
                albedo = float(np.mean(rgba[:3]))
        if euler is not None:
            a.append(f'euler="{euler[0]:.4f} {euler[1]:.4f} {euler[2]:.4f}"')
        (self.world if target is None else target).append(f"<geom {' '.join(a)}/>")
        if tags:
            self.spec_tags[name] = tags
        self.spec_albedo[name] = 0.5 if albedo is None else albedo
        if reflective:
            self.spec_refl.add(name)
        return name


#: distance (m) at which one texel should be no larger than one image pixel
NEAR_TEXEL_M = 4.0


def texel_density(cfg: SimConfig) -> float:
    """Texels per metre: a texel covers at most one image pixel at NEAR_TEXEL_M, so surface
    detail follows the render resolution instead of a fixed 256 px texture."""
    if cfg.texel_px_per_m > 0:
        return float(cfg.texel_px_per_m)
    footprint = NEAR_TEXEL_M * 2 * np.tan(np.radians(cfg.fovy_deg) / 2) / cfg.height
    return float(1.0 / footprint)


@functools.lru_cache(maxsize=2)
def _ground_png(key: int, env: str, px_per_m: float, max_px: int) -> tuple[bytes, float]:
    img = _ground_tile(key, env, px_per_m, max_px)
    return tx.encode_png(img), float(img.mean() / 255.0)


def _ground_tile(key: int, env: str, px_per_m: float, max_px: int) -> np.ndarray:
    """One grid cell of asphalt centred on an intersection, with both roads' markings.

    Cached per process as PNG (keyed by a draw from the map stream): every session of an
    environment drives on the same ground, and this is the costliest texture to make.
    """
    rng = np.random.default_rng(key)
    st = STYLES[env]
    pitch = st.block + st.road_w
    px = tx.texture_px(pitch, px_per_m, hi=max_px)
    img = tx.asphalt(rng, px, px / pitch, st.asphalt_tone)
    m_per_px = pitch / px
    c = px / 2

    def px_of(m: float) -> int:
        return int(round(c + m / m_per_px))

    white, yellow = (225, 225, 220), (225, 185, 40)
    half_road = st.road_w / 2
    lines: list[tuple[float, float, tuple[int, int, int], bool]] = [
        (half_road - 0.35, 0.15, white, False), (-(half_road - 0.35), 0.15, white, False)]
    if env == "city":
        lines += [(0.12, 0.12, yellow, False), (-0.12, 0.12, yellow, False),
                  (3.0, 0.15, white, True), (-3.0, 0.15, white, True)]
    else:
        lines += [(0.0, 0.12, yellow, True)]
    along = np.arange(px)
    along_m = (along - c) * m_per_px
    outside = np.abs(along_m) > half_road + 0.5  # no markings inside the intersection
    dash = (np.mod(along_m, 6.0) < 3.0) & outside
    for off, w, col, dashed in lines:
        r0, r1 = px_of(off - w / 2), max(px_of(off - w / 2) + 1, px_of(off + w / 2))
        mask = dash if dashed else outside
        img[r0:r1, mask] = col  # road along x: rows = y offset
        img[mask, r0:r1] = col  # road along y
    # stop lines
    for sgn in (-1, 1):
        a0, a1 = px_of(sgn * (half_road + 1.0) - 0.2), px_of(sgn * (half_road + 1.0) + 0.2)
        a0, a1 = min(a0, a1), max(a0, a1)
        r0 = px_of(0.3 if sgn > 0 else -half_road)
        r1 = px_of(half_road if sgn > 0 else -0.3)
        img[r0:r1, a0:a1] = white
        c0 = px_of(-half_road if sgn > 0 else 0.3)
        c1 = px_of(-0.3 if sgn > 0 else half_road)
        img[a0:a1, c0:c1] = white
    return img


def build_scene(cfg: SimConfig, env: str, seed: int, session: int, route: Route,
                weather: str, low_light: bool, rngs: dict[str, np.random.Generator]) -> SceneSpec:
    """Build the MJCF of one session. `rngs['map']` must depend on (seed, env) only."""
    if env not in STYLES:
        raise ValueError(f"unknown environment {env!r}; expected one of {tuple(STYLES)}")
    hc = cfg.hard_cases
    st = STYLES[env]
    g = grid_for(env)
    rm, rs = rngs["map"], rngs["session"]
    b = _Builder()
    rep_bit = BIT["repetitive_textures"] if hc.repetitive_textures else 0
    ppm = texel_density(cfg)

    # ---------------- textures and materials ----------------
    wet = weather == "wet"
    b.texture_png("ground", *_ground_png(int(rm.integers(2**62)), env, ppm, cfg.max_texture_px))
    n_cells = st.n + 2  # tile centres land on intersections for this plane size
    road_refl = 0.18 if (wet and hc.puddles) else 0.0
    ground_tags = BIT["puddles"] if (wet and hc.puddles) else 0
    b.material("ground", texture="ground", repeat=(n_cells, n_cells),
               rgba=(0.75, 0.75, 0.8, 1) if wet else (1, 1, 1, 1),
               reflectance=road_refl, tags=ground_tags, specular=0.4 if wet else 0.1)
    plain_bit = BIT["textureless_walls"] if hc.textureless_walls else 0
    if env == "city":
        b.texture("walk", tx.tiles(rm, (0.62, 0.62, 0.60), ppm, slab_m=0.5))
        b.material("walk", texture="walk", repeat=(0.25, 0.25), uniform=True)
        facades = []
        for k, (wall, glass) in enumerate([((0.62, 0.62, 0.64), (0.25, 0.32, 0.42)),
                                           ((0.55, 0.52, 0.48), (0.20, 0.26, 0.33)),
                                           ((0.72, 0.72, 0.74), (0.30, 0.38, 0.50))]):
            b.texture(f"fac{k}", tx.window_facade(rm, wall, glass, ppm))
            facades.append(b.material(f"fac{k}", texture=f"fac{k}", repeat=(1 / 14, 1 / 14),
                                      uniform=True))
        b.texture("glass", tx.glass_curtain(rm, (0.45, 0.58, 0.70), ppm))
        facades.append(b.material("glass", texture="glass", repeat=(1 / 9, 1 / 9),
                                  uniform=True, specular=0.8, shininess=0.8))
        plain_cols = [(0.70, 0.70, 0.70), (0.58, 0.60, 0.63)]
        veg = ((0.10, 0.22, 0.08), (0.25, 0.45, 0.15))
    else:
        b.texture("walk", tx.tiles(rm, (0.72, 0.68, 0.60), ppm, slab_m=0.8))
        b.material("walk", texture="walk", repeat=(0.25, 0.25), uniform=True)
        facades = []
        for k, col in enumerate([(0.62, 0.28, 0.18), (0.55, 0.30, 0.20)]):
            b.texture(f"brick{k}", tx.brick(rm, col, ppm))
            facades.append(b.material(f"brick{k}", texture=f"brick{k}", repeat=(1 / 3, 1 / 3),
                                      uniform=True))
        for k, col in enumerate([(0.85, 0.78, 0.60), (0.70, 0.80, 0.75), (0.90, 0.88, 0.82)]):
            b.texture(f"siding{k}", tx.siding(rm, col, ppm))
            facades.append(b.material(f"siding{k}", texture=f"siding{k}", repeat=(1 / 3, 1 / 3),
                                      uniform=True))
        plain_cols = [(0.93, 0.86, 0.70), (0.86, 0.74, 0.62)]
        veg = ((0.12, 0.30, 0.06), (0.35, 0.58, 0.16))
    for k, col in enumerate(plain_cols):
        b.texture(f"plain{k}", tx.plain(col, rm))
        b.material(f"plain{k}", texture=f"plain{k}", repeat=(0.05, 0.05), uniform=True,
                   tags=plain_bit)
    b.texture("lawn", tx.vegetation(rm, veg[0], veg[1], ppm))
    b.material("lawn", texture="lawn", repeat=(0.5, 0.5), uniform=True)
    b.texture("leafy", tx.vegetation(rm, (veg[0][0] * 0.8, veg[0][1] * 0.9, veg[0][2]),
                                    (veg[1][0] * 0.9, veg[1][1], veg[1][2] * 0.8), ppm))
    b.material("leafy", texture="leafy", repeat=(0.5, 0.5), uniform=True)
    # Repetitive textures as they hurt stereo in the world: strictly periodic louvred
    # facades and zebra crossings (one period shift matches as well as the true one).
    repetitive: list[str] = []
    if hc.repetitive_textures:
        for k, col in enumerate([(0.70, 0.70, 0.72), (0.55, 0.45, 0.35)]):
            period = 0.5 + 0.2 * k
            b.texture(f"louvre{k}", tx.louvres(rm, col, ppm, period_m=period))
            side = 1.0 / (period * round(4.8 / period))
            repetitive.append(b.material(f"louvre{k}", texture=f"louvre{k}",
                                         repeat=(side, side), uniform=True, tags=rep_bit))
        b.texture("zebra", tx.zebra(ppm, st.road_w - 0.6, 3.0))
        b.material("zebra", texture="zebra", repeat=(1, 1), tags=rep_bit)
    b.texture("carbody", tx.car_body(rm, ppm))
    b.material("carbody", texture="carbody", repeat=(1, 1), specular=0.6, shininess=0.6)
    signs = []
    for k in range(4):
        b.texture(f"sign{k}", tx.sign(rm, ppm))
        signs.append(b.material(f"sign{k}", texture=f"sign{k}", repeat=(1, 1)))
    b.material("roof", rgba=(0.30, 0.22, 0.20, 1) if env == "neighborhood" else (0.4, 0.4, 0.42, 1))
    b.material("trunk", rgba=(0.30, 0.22, 0.14, 1))
    b.material("pole", rgba=(0.35, 0.36, 0.38, 1) if env == "city" else (0.40, 0.30, 0.20, 1))
    b.material("lamp", rgba=(1.0, 0.95, 0.8, 1), emission=2.0 if low_light else 0.3)
    b.texture("puddle", tx.patch(rs, "puddle"))
    b.material("puddle_refl", texture="puddle", repeat=(1, 1), reflectance=0.6,
               tags=BIT["puddles"], specular=0.9, shininess=0.9)
    b.material("puddle", texture="puddle", repeat=(1, 1), tags=BIT["puddles"], specular=0.9,
               shininess=0.9)
    if weather == "snow":
        b.texture("snow", tx.patch(rs, "snow"))
        b.material("snow", texture="snow", repeat=(1, 1))
    if weather == "leaves":
        b.texture("leaves", tx.patch(rs, "leaves"))
        b.material("leaves", texture="leaves", repeat=(1, 1))

    # ---------------- map: ground, blocks, buildings, vegetation, street furniture -------
    pitch = g.pitch
    centre = (st.n - 1) / 2 * pitch
    half = n_cells * pitch / 2
    b.geom("ground", "plane", (centre, centre, 0), (half, half, 1.0), mat="ground")
    hb = st.block / 2
    lamps: list[tuple[float, float, float]] = []
    car_cols = [(0.7, 0.1, 0.1), (0.1, 0.2, 0.6), (0.8, 0.8, 0.8), (0.1, 0.1, 0.1),
                (0.5, 0.5, 0.55), (0.2, 0.4, 0.3)]
    for bi in range(-1, st.n):
        for bj in range(-1, st.n):
            # every side is built up, also where the walk never drives: a street seen to
            # its end must show a town, not the edge of the world
            sides = list(range(4))
            if not sides:
                continue
            cx, cy = (bi + 0.5) * pitch, (bj + 0.5) * pitch
            b.geom("blk", "box", (cx, cy, 0.075), (hb, hb, 0.075), mat="walk")
            inner = hb - st.sidewalk
            if env == "neighborhood":
                b.geom("lawn", "box", (cx, cy, 0.09), (inner, inner, 0.09), mat="lawn")
            for side in sides:
                ang = side * np.pi / 2
                fwd = np.array([np.cos(ang), np.sin(ang)])  # outward normal of this side
                tan = np.array([-fwd[1], fwd[0]])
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
                    plain = hc.textureless_walls and rm.random() < 0.3
                    louvred = bool(repetitive) and not plain and rm.random() < 0.25
                    if plain:
                        mat = f"plain{int(rm.integers(0, len(plain_cols)))}"
                    elif louvred:
                        mat = repetitive[int(rm.integers(0, len(repetitive)))]
                    else:
                        mat = facades[int(rm.integers(0, len(facades)))]
                    hx, hy = (depth / 2, w / 2 - 0.3) if side % 2 == 0 else (w / 2 - 0.3, depth / 2)
                    b.geom("bld", "box", (c[0], c[1], h / 2), (hx, hy, h / 2), mat=mat)
                    if env == "neighborhood":
                        # gable roof: a box rotated 45 degrees about the ridge axis
                        b.geom("roof", "box", (c[0], c[1], h), _roof_size(hx, hy), mat="roof",
                               euler=_roof_euler(hx, hy))
                        if rm.random() < 0.3:  # hedge along the front lawn
                            hc_pos = np.array([cx, cy]) + fwd * (inner - 0.6) + tan * mid
                            hx2, hy2 = (0.4, w / 2 - 1) if side % 2 == 0 else (w / 2 - 1, 0.4)
                            b.geom("hedge", "box", (hc_pos[0], hc_pos[1], 0.6), (hx2, hy2, 0.5),
                                   mat="leafy")
                    pos_along += w
                # street furniture along the kerb of this side, only where the walk can
                # drive past it (outer sides show their buildings at the end of a street)
                if not _faces_road(bi, bj, side, st.n):
                    continue
                kerb = hb - 0.6
                for k in range(1):
                    n_poles = 1
                    a = (k + 0.5) / n_poles * 2 * inner - inner + float(rm.uniform(-3, 3))
                    p = np.array([cx, cy]) + fwd * kerb + tan * a
                    ph = 6.5 if env == "city" else 5.0
                    b.geom("pole", "cylinder", (p[0], p[1], ph / 2), (0.09, ph / 2), mat="pole")
                    arm = p + fwd * 1.2
                    lamps.append((arm[0], arm[1], ph))
                    if low_light:  # lamp heads matter only at night (glow, glare)
                        b.geom("lamp", "box", (arm[0], arm[1], ph), (0.35, 0.35, 0.08),
                               mat="lamp")
                if hc.textureless_walls:
                    # uniformly painted street furniture close to the road (utility
                    # cabinets, concrete barriers, garden walls): textureless obstacles
                    # in the obstacle detector's range
                    for _ in range(int(rm.integers(0, 3))):
                        a = float(rm.uniform(-inner + 2, inner - 2))
                        p = np.array([cx, cy]) + fwd * (kerb - 0.5) + tan * a
                        ln, ht = (float(rm.uniform(0.8, 3.0)), float(rm.uniform(0.8, 1.5)))
                        hx, hy = (0.3, ln / 2) if side % 2 == 0 else (ln / 2, 0.3)
                        b.geom("plainobj", "box", (p[0], p[1], ht / 2), (hx, hy, ht / 2),
                               mat=f"plain{int(rm.integers(0, len(plain_cols)))}")
                # a sign post facing the traffic of this side
                a = float(rm.uniform(-inner + 3, inner - 3))
                p = np.array([cx, cy]) + fwd * (kerb - 0.2) + tan * a
                b.geom("spost", "cylinder", (p[0], p[1], 1.25), (0.04, 1.25), mat="pole")
                face = np.arctan2(tan[1], tan[0])
                b.geom("sign", "box", (p[0], p[1], 2.6), (0.03, 0.35, 0.35),
                       mat=signs[int(rm.integers(0, len(signs)))], euler=(0, 0, face))
                n_trees = int(rm.integers(0, 2)) if env == "city" else int(rm.integers(1, 3))
                for _ in range(n_trees):
                    a = float(rm.uniform(-inner + 2, inner - 2))
                    back = 0.6 if env == "city" else 2.5
                    p = np.array([cx, cy]) + fwd * (kerb - back) + tan * a
                    th = float(rm.uniform(2.0, 3.5))
                    b.geom("trunk", "cylinder", (p[0], p[1], th / 2), (0.15, th / 2), mat="trunk")
                    cr = float(rm.uniform(1.5, 2.8))
                    b.geom("canopy", "ellipsoid", (p[0], p[1], th + cr * 0.8),
                           (cr, cr, cr * 0.9), mat="leafy")
                if rm.random() < 0.5:  # parked car on the road beside this kerb
                    a = float(rm.uniform(-inner + 4, inner - 4))
                    p = np.array([cx, cy]) + fwd * (hb + 1.1) + tan * a
                    col = car_cols[int(rm.integers(0, len(car_cols)))]
                    _car(b, "pcar", p, ang + np.pi / 2, col)

    if repetitive:  # zebra crossings on the approaches of every junction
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

    # skyline backdrop around the town, beyond the ground's edge, closing every view
    edge = half + 6.0
    sky_mat = facades[0]
    for k in range(4):
        ang = k * np.pi / 2
        d = np.array([np.cos(ang), np.sin(ang)])
        c = np.array([centre, centre]) + d * edge
        hx, hy = (3.0, edge) if k % 2 == 0 else (edge, 3.0)
        sky_h = 20.0 if env == "city" else 5.0
        b.geom("skyline", "box", (c[0], c[1], sky_h), (hx, hy, sky_h), mat=sky_mat)

    # ---------------- per-session dressing along the route ----------------
    spec_actors: list[Actor] = []
    banners: list[Banner] = []
    dyn_bit = BIT["dynamic_objects"]
    body_xml: list[str] = []
    L = route.length
    if hc.dynamic_objects:
        for k, (kind, lateral, s0, speed) in enumerate(
                [("lead", 0.0, 14.0, 0.0), ("oncoming", 2 * st.lane_offset, 60.0, 6.0),
                 ("oncoming", 2 * st.lane_offset, 140.0, 5.0)]):
            body = f"dyn_car{k}"
            col = car_cols[int(rs.integers(0, len(car_cols)))]
            geoms: list[str] = []
            _car(b, f"dyncar{k}_", np.zeros(2), 0.0, col, target=geoms, tags=dyn_bit)
            body_xml.append(f'<body name="{body}" mocap="true">{"".join(geoms)}</body>')
            spec_actors.append(Actor(body, kind, lateral, s0 + float(rs.uniform(0, 6)), speed,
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
            body_xml.append(f'<body name="{body}" mocap="true">{"".join(geoms)}</body>')
            lateral = -(st.road_w / 2 - st.lane_offset + 1.2) if k % 2 == 0 else \
                (st.road_w / 2 + st.lane_offset + 1.2)
            spec_actors.append(Actor(body, "ped", lateral, 12.0 + k * L / n_peds * 0.5,
                                     float(rs.uniform(0.8, 1.6)) * (1 if k % 3 else -1),
                                     (0.25, 0.25, 0.9), 0.9))
    if hc.moving_shadows:
        s = 30.0
        k = 0
        while s < L:
            body = f"banner{k}"
            geoms = []
            col = tuple(float(c) for c in rs.uniform(0.2, 0.9, 3))
            b.geom(f"banner{k}_", "box", (0, 0, 0), (0.05, 1.6, 0.7), rgba=(*col, 1),
                   target=geoms)
            body_xml.append(f'<body name="{body}" mocap="true">{"".join(geoms)}</body>')
            banners.append(Banner(body, s, 5.5 + float(rs.uniform(0, 1.5)),
                                  float(rs.uniform(1.5, 3.0)), float(rs.uniform(0.8, 1.6)),
                                  float(rs.uniform(0, 2 * np.pi)), (0.05, 1.6, 0.7)))
            s += float(rs.uniform(25, 45))
            k += 1

    puddles: list[tuple[str, float, float]] = []
    if hc.puddles:
        n_p = max(4, int(L / (12 if wet else 30)))
        for k in range(n_p):
            s = 8.0 + k * (L - 8.0) / n_p + float(rs.uniform(0, 4))
            xy, yaw = route.point_at(s, float(rs.uniform(-1.2, 1.2)))
            name = b.geom("puddle", "box", (xy[0], xy[1], 0.004),
                          (float(rs.uniform(0.8, 2.0)), float(rs.uniform(0.5, 1.2)), 0.004),
                          mat="puddle", euler=(0, 0, float(yaw) + float(rs.uniform(-0.5, 0.5))),
                          reflective=True)
            puddles.append((name, float(xy[0]), float(xy[1])))
    if weather in ("snow", "leaves"):
        n_p = int(L / 10)
        for _ in range(n_p):
            s = float(rs.uniform(0, L))
            lat = float(rs.uniform(-st.road_w, st.road_w * 0.6))
            xy, yaw = route.point_at(s, lat)
            r = float(rs.uniform(0.6, 2.5))
            b.geom(weather, "box", (xy[0], xy[1], 0.006 if abs(lat) < st.road_w / 2 + 1 else 0.16),
                   (r, r * float(rs.uniform(0.4, 1.0)), 0.005), mat=weather,
                   euler=(0, 0, float(rs.uniform(0, np.pi))))

    # ---------------- lights, sky, fog ----------------
    yaw0 = float(route.yaw[0])
    if hc.glare:  # low sun down the first street: glare
        sun_az = yaw0 + float(rs.uniform(-0.08, 0.08))
        sun_el = float(rs.uniform(0.40, 0.50))
    else:  # no glare wanted: a high sun, the same for every session of the town
        sun_az = float(rm.uniform(0, 2 * np.pi))
        sun_el = float(rm.uniform(1.15, 1.35))
    to_sun = np.array([np.cos(sun_el) * np.cos(sun_az), np.cos(sun_el) * np.sin(sun_az),
                       np.sin(sun_el)])
    sun_dir = -to_sun
    sun_pos = to_sun * 60.0
    if low_light:
        sun_light = (f'<light name="sun" directional="true" castshadow="false" pos="{_v(sun_pos)}" '
                     f'dir="{_v(sun_dir)}" diffuse="0.06 0.06 0.09" specular="0 0 0" '
                     'ambient="0.02 0.02 0.03"/>')
        sky = ("0.02 0.02 0.05", "0.05 0.06 0.10")
        head = '<headlight ambient="0.02 0.02 0.02" diffuse="0.05 0.05 0.05" specular="0 0 0"/>'
    else:
        sun_light = (f'<light name="sun" directional="true" castshadow="true" pos="{_v(sun_pos)}" '
                     f'dir="{_v(sun_dir)}" diffuse="0.75 0.72 0.66" specular="0.3 0.3 0.3" '
                     f'ambient="0.45 0.45 0.48"/>')
        sky = (("0.55 0.57 0.60", "0.80 0.80 0.82") if weather in ("wet", "fog", "snow") else
               (("0.35 0.55 0.85", "0.85 0.90 0.95") if env == "city" else
                ("0.45 0.62 0.90", "0.95 0.90 0.80")))
        head = ('<headlight ambient="0.15 0.15 0.15" diffuse="0.2 0.2 0.2" '
                'specular="0.05 0.05 0.05"/>')
    fog = weather in ("fog", "snow")
    fog_rgba = "0.75 0.76 0.78 1" if not low_light else "0.05 0.05 0.07 1"
    fogstart, fogend = (0.05, 0.6) if weather == "fog" else (0.3, 2.5)
    rig = rig_xml(cfg, own_shadow=hc.own_shadow, low_light=low_light, builder=b)
    offw = max(cfg.width, cfg.supervisory.width)
    offh = max(cfg.height, cfg.supervisory.height)
    xml = f"""<mujoco model="{env}_s{session:03d}">
<compiler texturedir="."/>
<statistic extent="{EXTENT}" center="{centre:.2f} {centre:.2f} 0"/>
<visual>
  <global offwidth="{offw}" offheight="{offh}" fovy="{cfg.fovy_deg}"/>
  <quality shadowsize="{cfg.shadow_size}" offsamples="{cfg.msaa_samples}" numslices="12"
           numstacks="6" numquads="1"/>
  <map znear="0.001" zfar="8" fogstart="{fogstart}" fogend="{fogend}" shadowclip="0.5" haze="0.3"/>
  {head}
  <rgba fog="{fog_rgba}" haze="{fog_rgba}"/>
</visual>
<asset>
  <texture name="sky" type="skybox" builtin="gradient" rgb1="{sky[0]}" rgb2="{sky[1]}"
           width="256" height="256"/>
  {"".join(b.tex)}
  {"".join(b.mat)}
</asset>
<worldbody>
  <body name="sunrig" mocap="true">{sun_light}</body>
  {"".join(b.world)}
  {"".join(body_xml)}
  {rig}
</worldbody>
</mujoco>"""
    return SceneSpec(xml=xml, assets=b.assets, geom_tags=b.spec_tags, geom_albedo=b.spec_albedo,
                     reflective=b.spec_refl, puddles=puddles, actors=spec_actors, banners=banners,
                     lamps=np.asarray(lamps, float).reshape(-1, 3), sun_dir=sun_dir,
                     low_light=low_light, fog=fog, weather=weather)


def _faces_road(bi: int, bj: int, side: int, n: int) -> bool:
    """Whether side (0:+x, 1:+y, 2:-x, 3:-y) of block (bi, bj) borders a road segment."""
    if side == 0:
        return 0 <= bi + 1 <= n - 1 and 0 <= bj <= n - 2
    if side == 1:
        return 0 <= bj + 1 <= n - 1 and 0 <= bi <= n - 2
    if side == 2:
        return 0 <= bi <= n - 1 and 0 <= bj <= n - 2
    return 0 <= bj <= n - 1 and 0 <= bi <= n - 2


def _v(a: np.ndarray) -> str:
    return " ".join(f"{float(x):.4f}" for x in a)


def _roof_size(hx: float, hy: float) -> tuple[float, float, float]:
    r = min(hx, hy) / np.sqrt(2) * 1.02
    return (max(hx, hy) + 0.2, r, r) if hx >= hy else (r, max(hx, hy) + 0.2, r)


def _roof_euler(hx: float, hy: float) -> tuple[float, float, float]:
    return (np.pi / 4, 0.0, 0.0) if hx >= hy else (0.0, np.pi / 4, 0.0)


def _car(b: _Builder, prefix: str, p: np.ndarray, yaw: float, col, *,
         target: list[str] | None = None, tags: int = 0) -> None:
    """A car as body + cabin boxes (local x forward)."""
    c, s = np.cos(yaw), np.sin(yaw)
    b.geom(prefix, "box", (p[0], p[1], 0.55), (2.2, 0.9, 0.4), mat="carbody",
           rgba=(*(min(1.0, 1.2 * v) for v in col), 1), euler=(0, 0, yaw), tags=tags,
           target=target)
    off = np.array([-0.3 * c, -0.3 * s])
    b.geom(prefix, "box", (p[0] + off[0], p[1] + off[1], 1.2), (1.2, 0.8, 0.3),
           rgba=(0.15, 0.18, 0.22, 1), euler=(0, 0, yaw), tags=tags, target=target)
