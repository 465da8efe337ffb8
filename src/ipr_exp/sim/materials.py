"""The scene's textures and materials: one palette per environment plus the session's patches.

Surfaces are textured at a density that follows the render resolution, so ordinary surfaces
carry detail for stereo to match; the hard cases (textureless walls, repetitive facades,
puddles) are materials whose tags pass on to every geom drawn with them. Draws from the map
stream come before any from the session stream, and always in the same order, so every
session of an environment sees the same town.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import textures as tx
from .config import SimConfig
from .ground_texture import ground_png
from .mjcf import MjcfBuilder
from .styles import STYLES
from .tags import BIT

#: distance (m) at which one texel should be no larger than one image pixel
NEAR_TEXEL_M = 4.0

Colour = tuple[float, float, float]


def texel_density(cfg: SimConfig) -> float:
    """Texels per metre: a texel covers at most one image pixel at NEAR_TEXEL_M, so surface
    detail follows the render resolution instead of a fixed 256 px texture."""
    if cfg.texel_px_per_m > 0:
        return float(cfg.texel_px_per_m)
    footprint = NEAR_TEXEL_M * 2 * np.tan(np.radians(cfg.fovy_deg) / 2) / cfg.height
    return float(1.0 / footprint)


@dataclass(frozen=True)
class Palette:
    """Material names the town picks from with the map stream."""

    facades: list[str]
    plain: list[str]  # textureless walls
    repetitive: list[str]  # strictly periodic facades; empty when that hard case is off
    signs: list[str]


def add_materials(b: MjcfBuilder, cfg: SimConfig, env: str, weather: str, low_light: bool,
                  rm: np.random.Generator, rs: np.random.Generator) -> Palette:
    """Every texture and material of one session's scene, in MJCF order."""
    hc = cfg.hard_cases
    ppm = texel_density(cfg)
    _ground(b, cfg, env, weather, ppm, rm)
    if env == "city":
        facades, plain_cols, veg = _city_surfaces(b, ppm, rm)
    else:
        facades, plain_cols, veg = _neighborhood_surfaces(b, ppm, rm)
    plain = _plain_walls(b, plain_cols, hc.textureless_walls, rm)
    _vegetation(b, veg, ppm, rm)
    repetitive = (_repetitive_surfaces(b, env, ppm, rm) if hc.repetitive_textures else [])
    signs = _props(b, env, low_light, ppm, rm)
    _patches(b, weather, rs)
    return Palette(facades=facades, plain=plain, repetitive=repetitive, signs=signs)


def _ground(b: MjcfBuilder, cfg: SimConfig, env: str, weather: str, ppm: float,
            rm: np.random.Generator) -> None:
    """Asphalt tiled once per grid cell; in wet weather with puddles on, the whole road is
    darker, glossier and reflective, and tagged as a puddle."""
    hc = cfg.hard_cases
    st = STYLES[env]
    wet = weather == "wet"
    b.texture_png("ground", *ground_png(int(rm.integers(2**62)), env, ppm, cfg.max_texture_px))
    n_cells = st.ground_cells  # tile centres land on intersections for this plane size
    road_refl = 0.18 if (wet and hc.puddles) else 0.0
    ground_tags = BIT["puddles"] if (wet and hc.puddles) else 0
    b.material("ground", texture="ground", repeat=(n_cells, n_cells),
               rgba=(0.75, 0.75, 0.8, 1) if wet else (1, 1, 1, 1),
               reflectance=road_refl, tags=ground_tags, specular=0.4 if wet else 0.1)


def _city_surfaces(b: MjcfBuilder, ppm: float, rm: np.random.Generator
                   ) -> tuple[list[str], list[Colour], tuple[Colour, Colour]]:
    """Small paving slabs, window facades whose pattern repeats only every 14 m, and a glass
    curtain wall; grey plain walls and dark street trees."""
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
    return facades, [(0.70, 0.70, 0.70), (0.58, 0.60, 0.63)], ((0.10, 0.22, 0.08),
                                                                 (0.25, 0.45, 0.15))


def _neighborhood_surfaces(b: MjcfBuilder, ppm: float, rm: np.random.Generator
                           ) -> tuple[list[str], list[Colour], tuple[Colour, Colour]]:
    """Large paving slabs, brick and siding houses; warm plain walls and lighter foliage:
    a palette City never shows, so Neighborhood tests out of distribution."""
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
    return facades, [(0.93, 0.86, 0.70), (0.86, 0.74, 0.62)], ((0.12, 0.30, 0.06),
                                                                 (0.35, 0.58, 0.16))


def _plain_walls(b: MjcfBuilder, cols: list[Colour], tagged: bool,
                 rm: np.random.Generator) -> list[str]:
    """Near-uniform paint: nothing for stereo to match. Always made (the map stream draws
    the same either way); tagged textureless only when that hard case is on."""
    plain_bit = BIT["textureless_walls"] if tagged else 0
    names = []
    for k, col in enumerate(cols):
        b.texture(f"plain{k}", tx.plain(col, rm))
        names.append(b.material(f"plain{k}", texture=f"plain{k}", repeat=(0.05, 0.05),
                                uniform=True, tags=plain_bit))
    return names


def _vegetation(b: MjcfBuilder, veg: tuple[Colour, Colour], ppm: float,
                rm: np.random.Generator) -> None:
    """Lawn and a slightly different leafy texture for hedges and tree canopies."""
    b.texture("lawn", tx.vegetation(rm, veg[0], veg[1], ppm))
    b.material("lawn", texture="lawn", repeat=(0.5, 0.5), uniform=True)
    b.texture("leafy", tx.vegetation(rm, (veg[0][0] * 0.8, veg[0][1] * 0.9, veg[0][2]),
                                    (veg[1][0] * 0.9, veg[1][1], veg[1][2] * 0.8), ppm))
    b.material("leafy", texture="leafy", repeat=(0.5, 0.5), uniform=True)


def _repetitive_surfaces(b: MjcfBuilder, env: str, ppm: float,
                         rm: np.random.Generator) -> list[str]:
    """Repetitive textures as they hurt stereo in the world: strictly periodic louvred
    facades and zebra crossings (one period shift matches as well as the true one)."""
    rep_bit = BIT["repetitive_textures"]
    names = []
    for k, col in enumerate([(0.70, 0.70, 0.72), (0.55, 0.45, 0.35)]):
        period = 0.5 + 0.2 * k
        b.texture(f"louvre{k}", tx.louvres(rm, col, ppm, period_m=period))
        side = 1.0 / (period * round(4.8 / period))
        names.append(b.material(f"louvre{k}", texture=f"louvre{k}",
                                repeat=(side, side), uniform=True, tags=rep_bit))
    b.texture("zebra", tx.zebra(ppm, STYLES[env].road_w - 0.6, 3.0))
    b.material("zebra", texture="zebra", repeat=(1, 1), tags=rep_bit)
    return names


def _props(b: MjcfBuilder, env: str, low_light: bool, ppm: float,
           rm: np.random.Generator) -> list[str]:
    """Car bodies, signs, roofs, trunks, poles and lamp heads; lamps glow only at night."""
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
    return signs


def _patches(b: MjcfBuilder, weather: str, rs: np.random.Generator) -> None:
    """The session's puddle texture (a reflective and a matte material: the renderer
    reflects only the nearest puddles), and snow or leaf patches in that weather."""
    b.texture("puddle", tx.patch(rs, "puddle"))
    b.material("puddle_refl", texture="puddle", repeat=(1, 1), reflectance=0.6,
               tags=BIT["puddles"], specular=0.9, shininess=0.9)
    b.material("puddle", texture="puddle", repeat=(1, 1), tags=BIT["puddles"], specular=0.9,
               shininess=0.9)
    if weather in ("snow", "leaves"):
        b.texture(weather, tx.patch(rs, weather))
        b.material(weather, texture=weather, repeat=(1, 1))
