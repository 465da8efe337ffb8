"""Image-space effects added after rendering: glare / lens flare and low-light sensor noise."""

from __future__ import annotations

import numpy as np


def _project(K: np.ndarray, T_world_cam: np.ndarray, p_world: np.ndarray | None,
             direction: np.ndarray | None) -> tuple[float, float, float] | None:
    """Pixel (u, v) and depth of a world point or a direction at infinity; None if behind."""
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    pc = R.T @ direction if direction is not None else R.T @ (p_world - t)
    if pc[2] <= 0.05:
        return None
    u = K[0, 0] * pc[0] / pc[2] + K[0, 2]
    v = K[1, 1] * pc[1] / pc[2] + K[1, 2]
    return float(u), float(v), float(pc[2] if direction is None else np.inf)


def flare_layer(shape: tuple[int, int], u: float, v: float, strength: float, size: float,
                scale: int = 4) -> np.ndarray:
    """Additive RGB flare (float, 0..255 scale): glow, horizontal streak and ghosts.

    Evaluated on a grid `scale` times coarser and upsampled: the flare is smooth anyway."""
    import cv2

    H, W = shape
    if scale > 1 and H >= 8 * scale and W >= 8 * scale:
        small = _flare((H // scale, W // scale), u / scale, v / scale, strength, size)
        return cv2.resize(small, (W, H), interpolation=cv2.INTER_LINEAR)
    return _flare(shape, u, v, strength, size)


def _flare(shape: tuple[int, int], u: float, v: float, strength: float, size: float,
           ) -> np.ndarray:
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    dx, dy = xx + 0.5 - u, yy + 0.5 - v
    r2 = dx * dx + dy * dy
    s = size * w
    glow = np.exp(-r2 / (2 * s * s)) + 0.35 * np.exp(-r2 / (2 * (3 * s) ** 2))
    streak = np.exp(-(dy * dy) / (2 * (0.004 * h + 0.6) ** 2)) * np.exp(-np.abs(dx) / (0.35 * w))
    lum = strength * (glow + 0.5 * streak)
    out = lum[..., None] * np.array([1.0, 0.95, 0.85], np.float32)
    cx, cy = w / 2, h / 2
    for k, rad, col in ((0.5, 0.035, (0.6, 0.8, 1.0)), (1.3, 0.06, (1.0, 0.7, 0.4)),
                        (1.8, 0.025, (0.5, 1.0, 0.6))):
        gx, gy = cx + (cx - u) * k, cy + (cy - v) * k
        rr = np.sqrt((xx - gx) ** 2 + (yy - gy) ** 2)
        ring = np.clip(1.0 - np.abs(rr - rad * w) / (0.5 * rad * w), 0, 1)
        disc = (rr < rad * w) * 0.5
        out += (strength * 0.18 * (ring + disc))[..., None] * np.asarray(col, np.float32)
    return out


def glare(img: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, background: np.ndarray,
          depth: np.ndarray, sun_to: np.ndarray | None, lamps: np.ndarray,
          ) -> tuple[np.ndarray, np.ndarray]:
    """Add sun / lamp flare where the source is (nearly) in view and not occluded.

    Returns the new image and the mask of pixels where the added light is noticeable."""
    h, w = img.shape[:2]
    acc = np.zeros((h, w, 3), np.float32)
    if sun_to is not None:
        pr = _project(K, T_world_cam, None, sun_to)
        if pr is not None:
            u, v, _ = pr
            margin = 0.25 * w
            if -margin < u < w + margin and -margin < v < h + margin:
                iu, iv = int(np.clip(u, 0, w - 1)), int(np.clip(v, 0, h - 1))
                win = background[max(0, iv - 3):iv + 4, max(0, iu - 3):iu + 4]
                vis = float(win.mean()) if win.size else 0.0
                inside = 0 <= u < w and 0 <= v < h
                strength = 230.0 * vis * (1.0 if inside else 0.5)
                if strength > 1:
                    acc += flare_layer((h, w), u, v, strength, 0.05)
    for p in lamps:
        pr = _project(K, T_world_cam, p, None)
        if pr is None:
            continue
        u, v, z = pr
        if not (0 <= u < w and 0 <= v < h) or z > 60:
            continue
        d = depth[int(v), int(u)]
        if np.isfinite(d) and d < z - 1.0:
            continue  # occluded
        acc += flare_layer((h, w), u, v, 160.0 * min(1.0, 12.0 / z), 0.02 * min(2.0, 12.0 / z))
    if not acc.any():
        return img, np.zeros((h, w), bool)
    mask = acc.mean(axis=2) > 20.0
    out = np.clip(img.astype(np.float32) + acc, 0, 255).astype(np.uint8)
    return out, mask


def low_light_noise(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """High-gain sensor noise of a dark scene: shot-like plus read noise."""
    f = img.astype(np.float32)
    sigma = 2.5 + 0.08 * f
    f += rng.standard_normal(f.shape, dtype=np.float32) * sigma
    return np.clip(f, 0, 255).astype(np.uint8)


def exposure_gain(left: np.ndarray, scene_mask: np.ndarray, target: float,
                  max_gain: float) -> float:
    """A camera's auto-exposure: the gain bringing the median luminance of the metered
    pixels (`scene_mask`; the renderer meters the whole frame, sky included, so a bright
    sky is not blown out) to `target` (0-255), never darkening and at most `max_gain`."""
    lum = left.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    vals = lum[scene_mask]
    if vals.size == 0:
        return 1.0
    med = float(np.median(vals))
    return float(np.clip(target / max(med, 1.0), 1.0, max_gain))


def apply_gain(img: np.ndarray, gain: float) -> np.ndarray:
    """Scale a uint8 image by `gain`, saturating at 255 like a sensor."""
    if gain == 1.0:
        return img
    return np.clip(img.astype(np.float32) * gain + 0.5, 0, 255).astype(np.uint8)


def lens_blur(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian point-spread function of the lens (sigma in pixels)."""
    import cv2

    return cv2.GaussianBlur(img, (0, 0), sigma_px)
