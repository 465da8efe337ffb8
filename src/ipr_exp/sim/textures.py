"""Procedural textures (numpy images), passed to MuJoCo as in-memory PNG assets.

Each environment gets its own texture families and palette so that a network can tell the
in-distribution City from the out-of-distribution Neighborhood.
"""

from __future__ import annotations

import cv2
import numpy as np

TEX = 256  # side of the small fixed-size textures (weather patches, plain walls)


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


def detail(rng: np.random.Generator, h: int, w: int, px_per_m: float,
           wavelengths_m: tuple[float, ...] = (0.02, 0.05, 0.12, 0.3, 0.8),
           ) -> np.ndarray:
    """Zero-mean, roughly pink multi-scale noise in about [-1, 1], never tiled.

    Real surfaces carry detail at every scale: the fine octaves give a stereo matcher
    something to lock onto up close, the coarse ones survive mipmapping far away.
    Octaves finer than one texel are skipped.
    """
    acc = np.zeros((h, w), np.float32)
    tot = 0.0
    for lam in wavelengths_m:
        cells = lam * px_per_m
        if cells < 1.0:
            continue
        gh, gw = max(2, int(round(h / cells))), max(2, int(round(w / cells)))
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        if cells < 1.5:
            layer = cv2.resize(grid, (w, h), interpolation=cv2.INTER_NEAREST)
        else:
            layer = cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        amp = lam ** 0.35
        acc += amp * layer
        tot += amp * amp
    if tot == 0.0:
        return acc
    return np.clip(acc / (2.0 * np.sqrt(tot)), -1.0, 1.0)


def texture_px(extent_m: float, px_per_m: float, lo: int = 64, hi: int = 4096) -> int:
    """Texture side for a surface of `extent_m` metres at `px_per_m` texels per metre."""
    return int(np.clip(round(extent_m * px_per_m / 16) * 16, lo, hi))


def asphalt(rng: np.random.Generator, px: int, px_per_m: float, tone: float) -> np.ndarray:
    """Grey asphalt: aggregate speckle, wear and patches; one untiled sheet."""
    g = detail(rng, px, px, px_per_m)
    g *= 0.28
    speckle = rng.random((px, px), dtype=np.float32)
    g[speckle > 0.93] += 0.5  # light stones
    g[speckle < 0.05] -= 0.45  # dark pits
    g += 0.15 * detail(rng, px, px, px_per_m, (2.0, 6.0))
    g += 1.0
    g *= tone * 255.0
    grey = np.clip(g, 0, 255).astype(np.uint8)
    blue = np.clip(g * 1.02, 0, 255).astype(np.uint8)
    return cv2.merge([grey, grey, blue])


def plaster(rng: np.random.Generator, h: int, w: int, px_per_m: float,
            color: tuple[float, ...], strength: float = 0.18) -> np.ndarray:
    """Rendered wall surface: grain, stains and streaks (what makes a wall matchable)."""
    v = detail(rng, h, w, px_per_m)
    streak = cv2.resize(rng.standard_normal((2, max(2, w // 6))).astype(np.float32), (w, h),
                        interpolation=cv2.INTER_CUBIC)
    shade = 1.0 + strength * v + 0.03 * np.clip(streak, -2, 2)
    return np.asarray(color, np.float32) * shade[..., None]


def tiles(rng: np.random.Generator, color: tuple[float, float, float], px_per_m: float,
          slab_m: float = 0.5, extent_m: float = 4.0) -> np.ndarray:
    """Paving slabs / sidewalk tiles with dark joints and per-slab shade."""
    px = texture_px(extent_m, px_per_m)
    img = plaster(rng, px, px, px_per_m, color, 0.22)
    n = max(1, int(round(extent_m / slab_m)))
    step = px / n
    shade = rng.uniform(0.8, 1.15, (n, n)).astype(np.float32)
    idx = (np.arange(px) / step).astype(int).clip(0, n - 1)
    img *= shade[idx][:, idx][..., None]
    joint = max(1, int(round(0.015 * px_per_m)))
    for k in range(n):
        a = int(k * step)
        img[a:a + joint, :, :] *= 0.5
        img[:, a:a + joint, :] *= 0.5
    return _to_u8(img)


def vegetation(rng: np.random.Generator, lo: tuple[float, ...], hi: tuple[float, ...],
               px_per_m: float, extent_m: float = 2.0) -> np.ndarray:
    """Grass, hedge or canopy: leaf-sized clumps with dark gaps, at every scale."""
    px = texture_px(extent_m, px_per_m)
    v = 0.5 + 0.5 * detail(rng, px, px, px_per_m, (0.03, 0.08, 0.2, 0.5))
    leaves = rng.random((px, px)).astype(np.float32)
    v = np.clip(0.7 * v + 0.3 * leaves, 0, 1) ** 1.3
    return _to_u8(_colorize(v, lo, hi))


def _poster(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """An advert / shop sign: a bright panel with blocks and strokes (high-contrast corners)."""
    out = np.empty((h, w, 3), np.float32)
    out[:] = rng.uniform(0.1, 0.95, 3)
    for _ in range(int(rng.integers(3, 8))):
        y0, x0 = int(rng.integers(0, max(1, h - 2))), int(rng.integers(0, max(1, w - 2)))
        y1 = min(h, y0 + int(rng.integers(2, max(3, h // 2))))
        x1 = min(w, x0 + int(rng.integers(2, max(3, w // 2))))
        out[y0:y1, x0:x1] = rng.uniform(0.0, 1.0, 3)
    return out


#: window-frame colours of an office facade: black, dark grey, white, anodised bronze
_FRAMES = ((0.08, 0.08, 0.09), (0.3, 0.31, 0.33), (0.92, 0.92, 0.9), (0.42, 0.33, 0.24))


def window_facade(rng: np.random.Generator, wall: tuple[float, ...], glass: tuple[float, ...],
                  px_per_m: float, bay_m: float = 3.5, bays: int = 4) -> np.ndarray:
    """`bays` x `bays` storeys of a facade, every bay its own (panel tint, blinds, frames,
    ledges, adverts), so the pattern repeats only every bays * bay_m metres and a matcher
    or a corner detector finds structure at every distance."""
    px = texture_px(bays * bay_m, px_per_m, lo=128)
    img = plaster(rng, px, px, px_per_m, wall, 0.3)
    cell = px / bays
    for r in range(bays):
        for c in range(bays):
            ys, xs = int(r * cell), int(c * cell)
            ye, xe = int((r + 1) * cell), int((c + 1) * cell)
            img[ys:ye, xs:xe] *= rng.uniform(0.8, 1.2)  # panel-to-panel tint
            fw, fh = rng.uniform(0.45, 0.6), rng.uniform(0.42, 0.55)
            x0, x1 = int(c * cell + cell * (0.5 - fw / 2)), int(c * cell + cell * (0.5 + fw / 2))
            y0, y1 = int(r * cell + cell * (0.5 - fh / 2)), int(r * cell + cell * (0.5 + fh / 2))
            gy = np.linspace(1.0, 0.6, y1 - y0, dtype=np.float32)[:, None, None]
            pane = np.asarray(glass, np.float32) * gy * rng.uniform(0.7, 1.3)
            pane = pane * (1.0 + 0.25 * detail(rng, y1 - y0, x1 - x0, px_per_m,
                                                (0.1, 0.3)))[..., None]
            blind = rng.uniform(0.0, 0.8)  # a lowered blind covers the top of the pane
            yb = y0 + int(blind * (y1 - y0))
            pane[: yb - y0] = np.asarray(wall, np.float32) * rng.uniform(0.8, 1.35)
            frame = max(1, int(0.08 * px_per_m))
            img[y0 - frame:y1 + frame, x0 - frame:x1 + frame] = \
                np.asarray(_FRAMES[int(rng.integers(0, len(_FRAMES)))], np.float32)
            img[y0:y1, x0:x1] = pane
            img[y0:y1, (x0 + x1) // 2 - frame // 2:(x0 + x1) // 2 + frame // 2 + 1] *= 0.5
            img[y1 + frame:y1 + 3 * frame, x0 - 2 * frame:x1 + 2 * frame] *= 0.6  # sill
            if r == bays - 1 and rng.random() < 0.6:  # one storey in four: an advert
                ah, aw = int(0.25 * cell), int(0.18 * cell)
                ay, ax = int(r * cell + 0.55 * cell), int(c * cell + 0.04 * cell)
                img[ay:ay + ah, ax:ax + aw] = _poster(rng, ah, aw)
        ledge = max(1, int(0.12 * px_per_m))  # storey ledge with its shadow
        y = int((r + 1) * cell) - ledge
        img[y:y + ledge] *= 1.25
        img[y + ledge:y + 2 * ledge] *= 0.7
    return _to_u8(img)


def glass_curtain(rng: np.random.Generator, tint: tuple[float, ...], px_per_m: float,
                  pane_m: float = 1.5, panes: int = 6) -> np.ndarray:
    """Glass curtain wall: panes of varying tint and reflection, with thin frames."""
    px = texture_px(panes * pane_m, px_per_m, lo=128)
    img = np.empty((px, px, 3), np.float32)
    cell = px / panes
    grad = np.linspace(1.0, 0.55, int(np.ceil(cell)) + 1, dtype=np.float32)
    for r in range(panes):
        for c in range(panes):
            y0, y1, x0, x1 = int(r * cell), int((r + 1) * cell), int(c * cell), int((c + 1) * cell)
            tone = np.asarray(tint, np.float32) * rng.uniform(0.75, 1.2)
            img[y0:y1, x0:x1] = tone * grad[: y1 - y0, None, None]
    img *= (1.0 + 0.12 * detail(rng, px, px, px_per_m, (0.3, 1.0, 3.0)))[..., None]
    frame = max(1, int(0.05 * px_per_m))
    for k in range(panes):
        a = int(k * cell)
        img[a:a + frame, :, :] = 0.25
        img[:, a:a + frame, :] = 0.25
    return _to_u8(img)


def brick(rng: np.random.Generator, color: tuple[float, ...], px_per_m: float,
          extent_m: float = 3.0) -> np.ndarray:
    """Running-bond brick (6.5 x 21.5 cm + joints) with per-brick colour and grain."""
    px = texture_px(extent_m, px_per_m)
    rows, cols = int(round(extent_m / 0.075)), int(round(extent_m / 0.225))
    bh, bw = px / rows, px / cols
    img = np.empty((px, px, 3), np.float32)
    img[:] = (0.75, 0.72, 0.66)
    var = rng.uniform(0.7, 1.2, (rows, cols + 1)).astype(np.float32)
    jt = max(1, int(round(0.01 * px_per_m)))
    for r in range(rows):
        off = (bw / 2) * (r % 2)
        y0, y1 = int(r * bh) + jt, int((r + 1) * bh)
        for c in range(-1, cols):
            x0, x1 = int(c * bw + off) + jt, min(px, int((c + 1) * bw + off))
            x0 = max(0, x0)
            if x1 > x0 and y1 > y0:
                img[y0:y1, x0:x1] = np.asarray(color) * var[r, c + 1]
    img *= (1.0 + 0.15 * detail(rng, px, px, px_per_m))[..., None]
    return _to_u8(img)


def siding(rng: np.random.Generator, color: tuple[float, ...], px_per_m: float,
           extent_m: float = 3.0) -> np.ndarray:
    """Horizontal wood siding boards (15 cm) with butt joints, knots and weathering."""
    px = texture_px(extent_m, px_per_m)
    boards = int(round(extent_m / 0.15))
    bh = px / boards
    y = np.arange(px, dtype=np.float32)[:, None]
    phase = (y % bh) / bh
    shade = 0.75 + 0.25 * phase
    img = plaster(rng, px, px, px_per_m, color, 0.2) * shade[..., None]
    jw = max(1, int(round(0.01 * px_per_m)))
    for r in range(boards):
        y0, y1 = int(r * bh), int((r + 1) * bh)
        for _ in range(int(rng.integers(1, 3))):  # butt joints at random positions
            x = int(rng.integers(0, px))
            img[y0:y1, x:x + jw] *= 0.55
    return _to_u8(img)


def louvres(rng: np.random.Generator, color: tuple[float, ...], px_per_m: float,
            period_m: float = 0.6, extent_m: float = 4.8) -> np.ndarray:
    """Louvred / slatted cladding: one slat (with its own grain) repeated exactly.

    The repetitive-texture hard case: every shift by one period matches as well as the
    true disparity, so only the surface's borders can tell a matcher which one is right.
    """
    period = max(4, int(round(period_m * px_per_m)))
    n = max(1, int(round(extent_m / period_m)))
    h = period * n
    x = np.arange(period, dtype=np.float32)
    prof = 0.6 + 0.4 * np.cos(2 * np.pi * x / period)
    slat = plaster(rng, h, period, px_per_m, color, 0.15) * prof[None, :, None]
    return _to_u8(np.tile(slat, (1, n, 1)))


def zebra(px_per_m: float, length_m: float, width_m: float) -> np.ndarray:
    """A zebra crossing: 0.5 m white bars with 0.5 m gaps across the road (periodic)."""
    h = texture_px(width_m, px_per_m, lo=16, hi=1024)
    w = texture_px(length_m, px_per_m, lo=32, hi=4096)
    x = np.arange(w) / w * length_m
    bars = (np.mod(x, 1.0) < 0.5).astype(np.float32)
    v = 0.22 + 0.66 * bars
    return _to_u8(np.repeat(np.repeat(v[None, :, None], h, axis=0), 3, axis=2))


def sign(rng: np.random.Generator, px_per_m: float, size_m: float = 0.7) -> np.ndarray:
    """A street sign: coloured plate with a border and random glyph strokes."""
    px = texture_px(size_m, px_per_m, lo=32, hi=512)
    pal = [(0.1, 0.35, 0.7), (0.8, 0.1, 0.1), (0.1, 0.5, 0.2), (0.95, 0.75, 0.1)]
    base = np.asarray(pal[int(rng.integers(0, len(pal)))], np.float32)
    img = np.ones((px, px, 3), np.float32) * base
    out = _to_u8(img)
    b = max(1, px // 14)
    cv2.rectangle(out, (b, b), (px - 1 - b, px - 1 - b), (240, 240, 240), max(1, b // 2 + 1))
    for _ in range(int(rng.integers(3, 7))):
        p0 = tuple(int(c) for c in rng.integers(2 * b, px - 2 * b, 2))
        p1 = tuple(int(c) for c in rng.integers(2 * b, px - 2 * b, 2))
        cv2.line(out, p0, p1, (245, 245, 245), max(1, px // 18))
    return out


def car_body(rng: np.random.Generator, px_per_m: float, length_m: float = 4.4) -> np.ndarray:
    """Neutral car-side texture (tinted per car by the geom colour): paint with dirt and
    reflections, door seams, a trim strip, dark wheel arches and lights."""
    w = texture_px(length_m, px_per_m, lo=64, hi=1024)
    h = max(16, w // 4)
    img = 0.8 * (1.0 + 0.18 * detail(rng, h, w, px_per_m, (0.05, 0.2, 0.6)))[..., None] * \
        np.ones(3, np.float32)
    img = img.astype(np.float32)
    for x in (0.33, 0.55):  # door seams
        c = int(x * w)
        img[: int(0.8 * h), c:c + max(1, w // 200)] *= 0.35
    img[int(0.45 * h):int(0.5 * h)] = 0.95  # trim strip
    for x in (0.18, 0.8):  # wheel arches with tyres
        cv2.circle(img, (int(x * w), h), int(0.35 * h), (0.08, 0.08, 0.08), -1)
    img[int(0.2 * h):int(0.35 * h), : max(2, w // 30)] = (0.9, 0.2, 0.1)  # lights
    img[int(0.2 * h):int(0.35 * h), -max(2, w // 30):] = (1.0, 0.95, 0.8)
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
