"""The road surface: one grid cell of asphalt centred on an intersection, with its markings.

One untiled sheet per cell (tiled over the ground plane so every tile centre lands on an
intersection) gives aggregate speckle and wear that do not repeat within a street, and
markings that line up with the roads the routes drive on.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from . import textures as tx
from .styles import STYLES

_WHITE, _YELLOW = (225, 225, 220), (225, 185, 40)


@functools.lru_cache(maxsize=2)
def ground_png(key: int, env: str, px_per_m: float, max_px: int) -> tuple[bytes, float]:
    """The ground tile as PNG and its mean brightness.

    Cached per process (keyed by a draw from the map stream): every session of an
    environment drives on the same ground, and this is the costliest texture to make.
    """
    img = ground_tile(key, env, px_per_m, max_px)
    return tx.encode_png(img), float(img.mean() / 255.0)


def ground_tile(key: int, env: str, px_per_m: float, max_px: int) -> np.ndarray:
    """Asphalt of one cell with both roads' lane lines and the junction's stop lines."""
    rng = np.random.default_rng(key)
    st = STYLES[env]
    pitch = st.pitch
    px = tx.texture_px(pitch, px_per_m, hi=max_px)
    img = tx.asphalt(rng, px, px / pitch, st.asphalt_tone)
    m_per_px = pitch / px
    c = px / 2

    def px_of(m: float) -> int:
        return int(round(c + m / m_per_px))

    half_road = st.road_w / 2
    along_m = (np.arange(px) - c) * m_per_px
    _lane_lines(img, env, half_road, along_m, px_of)
    _stop_lines(img, half_road, px_of)
    return img


def _lane_lines(img: np.ndarray, env: str, half_road: float, along_m: np.ndarray,
                px_of: Callable[[float], int]) -> None:
    """Edge lines both ways; City has a double centre line and lane dashes, Neighborhood
    one dashed centre line. None inside the intersection, as on real roads."""
    lines: list[tuple[float, float, tuple[int, int, int], bool]] = [
        (half_road - 0.35, 0.15, _WHITE, False), (-(half_road - 0.35), 0.15, _WHITE, False)]
    if env == "city":
        lines += [(0.12, 0.12, _YELLOW, False), (-0.12, 0.12, _YELLOW, False),
                  (3.0, 0.15, _WHITE, True), (-3.0, 0.15, _WHITE, True)]
    else:
        lines += [(0.0, 0.12, _YELLOW, True)]
    outside = np.abs(along_m) > half_road + 0.5  # no markings inside the intersection
    dash = (np.mod(along_m, 6.0) < 3.0) & outside
    for off, w, col, dashed in lines:
        r0, r1 = px_of(off - w / 2), max(px_of(off - w / 2) + 1, px_of(off + w / 2))
        mask = dash if dashed else outside
        img[r0:r1, mask] = col  # road along x: rows = y offset
        img[mask, r0:r1] = col  # road along y


def _stop_lines(img: np.ndarray, half_road: float, px_of: Callable[[float], int]) -> None:
    """A stop line across the incoming lane of each of the junction's four approaches."""
    for sgn in (-1, 1):
        a0, a1 = px_of(sgn * (half_road + 1.0) - 0.2), px_of(sgn * (half_road + 1.0) + 0.2)
        a0, a1 = min(a0, a1), max(a0, a1)
        r0 = px_of(0.3 if sgn > 0 else -half_road)
        r1 = px_of(half_road if sgn > 0 else -0.3)
        img[r0:r1, a0:a1] = _WHITE
        c0 = px_of(-half_road if sgn > 0 else 0.3)
        c1 = px_of(-0.3 if sgn > 0 else half_road)
        img[a0:a1, c0:c1] = _WHITE
