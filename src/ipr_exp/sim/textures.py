"""Procedural textures (numpy images), passed to MuJoCo as in-memory PNG assets.

Each environment gets its own texture families and palette so that a network can tell the
in-distribution City from the out-of-distribution Neighborhood.
"""

from __future__ import annotations

import cv2
import numpy as np

TEX = 256  # texture side in pixels


def _noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Smooth value noise in [0,1]: a random grid of `cells` upsampled to `size` (bicubic)."""
    grid = rng.random((cells, cells)).astype(np.float32)
    grid = np.pad(grid, 1, mode="wrap")  # tileable-ish
    up = cv2.resize(grid, (size + 2 * size // cells, size + 2 * size // cells),
                    interpolation=cv2.INTER_CUBIC)
    o = size // cells
    return np.clip(up[o:o + size, o:o + size], 0.0, 1.0)


def _fbm(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> np.ndarray:
    """Sum of value-noise octaves, normalised to [0,1]."""
    acc = np.zeros((size, size), np.float32)
    amp, tot = 1.0, 0.0
    for c in octaves:
        acc += amp * _noise(rng, size, c)
        tot += amp
        amp *= 0.55
    return acc / tot


def _to_u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255.0, 0, 255).astype(np.uint8)


def _colorize(v: np.ndarray, lo: tuple[float, ...], hi: tuple[float, ...]) -> np.ndarray:
    lo_a, hi_a = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    return lo_a + v[..., None] * (hi_a - lo_a)


def asphalt(rng: np.random.Generator, grain: bool, tone: float) -> np.ndarray:
    """Grey asphalt; `grain` gives the high-frequency, repetitive aggregate texture."""
    base = _fbm(rng, TEX, (4, 16))
    if grain:
        fine = rng.random((TEX, TEX)).astype(np.float32)
        v = 0.45 * base + 0.55 * fine
        lo, hi = tone * 0.45, tone * 1.55
    else:
        v = base
        lo, hi = tone * 0.85, tone * 1.15
    return _to_u8(_colorize(v, (lo, lo, lo * 1.02), (hi, hi, hi * 1.02)))


def tiles(rng: np.random.Generator, color: tuple[float, float, float], n: int) -> np.ndarray:
    """Paving slabs / sidewalk tiles with dark joints."""
    v = 0.8 + 0.2 * _fbm(rng, TEX, (8, 32))
    img = _colorize(v, (0, 0, 0), color)
    step = TEX // n
    img[::step, :, :] *= 0.55
    img[:, ::step, :] *= 0.55
    return _to_u8(img)


def vegetation(rng: np.random.Generator, lo: tuple[float, ...], hi: tuple[float, ...],
               high_freq: bool) -> np.ndarray:
    """Grass, hedge or canopy; high-frequency speckle when `high_freq`."""
    if high_freq:
        v = 0.35 * _fbm(rng, TEX, (4, 8)) + 0.65 * rng.random((TEX, TEX)).astype(np.float32)
    else:
        v = _fbm(rng, TEX, (3, 6))
    return _to_u8(_colorize(v, lo, hi))


def window_facade(rng: np.random.Generator, wall: tuple[float, ...], glass: tuple[float, ...],
                  frac_w: float, frac_h: float) -> np.ndarray:
    """One storey x one bay of a facade: a window in a wall (tiled by MuJoCo)."""
    v = 0.85 + 0.15 * _fbm(rng, TEX, (4, 16))
    img = _colorize(v, (0, 0, 0), wall)
    x0, x1 = int(TEX * (0.5 - frac_w / 2)), int(TEX * (0.5 + frac_w / 2))
    y0, y1 = int(TEX * (0.5 - frac_h / 2)), int(TEX * (0.5 + frac_h / 2))
    gy = np.linspace(1.0, 0.6, y1 - y0, dtype=np.float32)[:, None, None]
    img[y0:y1, x0:x1] = np.asarray(glass, np.float32) * gy
    img[y0:y1, TEX // 2 - 2:TEX // 2 + 2] = np.asarray(wall, np.float32) * 0.7  # mullion
    return _to_u8(img)


def glass_curtain(rng: np.random.Generator, tint: tuple[float, ...]) -> np.ndarray:
    """Glass curtain wall: panes with thin frames and sky-like vertical gradient."""
    grad = np.linspace(1.0, 0.55, TEX, dtype=np.float32)[:, None]
    v = grad * (0.85 + 0.15 * _fbm(rng, TEX, (2, 4)))
    img = _colorize(v, (0, 0, 0), tint)
    img[:: TEX // 2, :, :] = 0.25
    img[:, :: TEX // 2, :] = 0.25
    return _to_u8(img)


def brick(rng: np.random.Generator, color: tuple[float, ...]) -> np.ndarray:
    """Running-bond brick with mortar joints and per-brick colour variation."""
    rows, cols = 16, 8
    bh, bw = TEX // rows, TEX // cols
    img = np.empty((TEX, TEX, 3), np.float32)
    img[:] = (0.75, 0.72, 0.66)
    var = rng.uniform(0.75, 1.15, (rows, cols + 1)).astype(np.float32)
    for r in range(rows):
        off = (bw // 2) * (r % 2)
        for c in range(-1, cols):
            x0 = c * bw + off + 1
            x1 = min(TEX, x0 + bw - 2)
            x0 = max(0, x0)
            if x1 > x0:
                img[r * bh + 1:(r + 1) * bh - 1, x0:x1] = np.asarray(color) * var[r, c + 1]
    img *= (0.9 + 0.1 * _fbm(rng, TEX, (8, 32)))[..., None]
    return _to_u8(img)


def siding(rng: np.random.Generator, color: tuple[float, ...]) -> np.ndarray:
    """Horizontal wood siding boards with wood grain and shadow lines."""
    boards = 12
    y = np.arange(TEX, dtype=np.float32)[:, None]
    phase = (y % (TEX / boards)) / (TEX / boards)
    shade = 0.75 + 0.25 * phase
    grain = 0.9 + 0.1 * cv2.resize(rng.random((TEX // 2, 8)).astype(np.float32), (TEX, TEX))
    img = np.asarray(color, np.float32) * (shade * grain)[..., None]
    return _to_u8(img)


def plain(color: tuple[float, ...], rng: np.random.Generator | None = None) -> np.ndarray:
    """Nearly uniform colour (textureless surfaces) with a barely visible low-freq shading."""
    v = np.ones((TEX // 4, TEX // 4), np.float32)
    if rng is not None:
        v = 0.97 + 0.03 * _fbm(rng, TEX // 4, (2,))
    return _to_u8(_colorize(v, (0, 0, 0), color))


def patch(rng: np.random.Generator, kind: str) -> np.ndarray:
    """Weather ground patches: puddle water, snow, leaf litter."""
    if kind == "puddle":
        v = _fbm(rng, TEX, (2, 4))
        return _to_u8(_colorize(v, (0.05, 0.06, 0.08), (0.14, 0.15, 0.18)))
    if kind == "snow":
        v = _fbm(rng, TEX, (4, 16))
        return _to_u8(_colorize(v, (0.80, 0.82, 0.86), (0.98, 0.98, 1.0)))
    if kind == "leaves":
        img = _colorize(_fbm(rng, TEX, (4, 8)), (0.25, 0.18, 0.08), (0.35, 0.25, 0.12))
        n = 900
        xs, ys = rng.integers(0, TEX, n), rng.integers(0, TEX, n)
        pal = np.array([[0.75, 0.35, 0.08], [0.85, 0.6, 0.1], [0.55, 0.2, 0.05],
                        [0.65, 0.5, 0.15]], np.float32)
        cols = pal[rng.integers(0, len(pal), n)]
        out = _to_u8(img)
        for x, y, c, a in zip(xs, ys, cols, rng.uniform(0, 180, n), strict=True):
            cv2.ellipse(out, (int(x), int(y)), (5, 3), float(a), 0, 360,
                        tuple(int(255 * ch) for ch in c), -1)
        return out
    raise ValueError(kind)


def encode_png(img: np.ndarray) -> bytes:
    """RGB uint8 image -> PNG bytes for MuJoCo's asset dictionary."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()
