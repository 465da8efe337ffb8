"""Per-pixel hard-case tags: geom-based (segmentation) and geometric (shadow ray tests)."""

from __future__ import annotations

import numpy as np

from .config import HARD_CASE_NAMES

BIT = {name: 1 << i for i, name in enumerate(HARD_CASE_NAMES)}
TAG_LEGEND = {str(i): name for i, name in enumerate(HARD_CASE_NAMES)}


def geom_lut(model_ngeom: int, tags_by_id: dict[int, int]) -> np.ndarray:
    """Lookup table indexed by geom id + 1 (index 0 = background) -> tag bits."""
    lut = np.zeros(model_ngeom + 1, np.uint16)
    for gid, bits in tags_by_id.items():
        lut[gid + 1] = bits
    return lut


def backproject(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, stride: int = 1,
                ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N,3) of the valid pixels of an OpenCV-camera depth map on a grid of
    every `stride`-th pixel, and the (subsampled) validity mask."""
    sub = depth[::stride, ::stride]
    valid = np.isfinite(sub)
    v, u = np.nonzero(valid)
    v, u = v * stride, u * stride
    z = sub[valid].astype(np.float64)
    x = (u + 0.5 - K[0, 2]) / K[0, 0] * z
    y = (v + 0.5 - K[1, 2]) / K[1, 1] * z
    pc = np.stack([x, y, z], axis=1)
    return pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3], valid


def ray_hits_box(p: np.ndarray, d: np.ndarray, center: np.ndarray, R: np.ndarray,
                 half: np.ndarray, tmax: np.ndarray | float) -> np.ndarray:
    """Slab test: does p + t d (0 < t < tmax) pass through the oriented box? Vectorised over p."""
    lp = (p - center) @ R  # into box frame
    ld = d @ R if d.ndim == 2 else np.broadcast_to(R.T @ d, lp.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(ld) < 1e-12, 1e-12, ld)
        t1 = (-half - lp) * inv
        t2 = (half - lp) * inv
    tnear = np.minimum(t1, t2).max(axis=1)
    tfar = np.maximum(t1, t2).min(axis=1)
    return (tnear <= tfar) & (tfar > 1e-3) & (tnear < tmax)


def shadow_mask(points: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                light_pos: np.ndarray | None = None, to_light_dir: np.ndarray | None = None,
                ) -> np.ndarray:
    """Which points are shadowed by any of `boxes` (center, R, half) w.r.t. a point light
    (`light_pos`) or a directional one (`to_light_dir`, pointing towards the light)."""
    out = np.zeros(len(points), bool)
    if not len(points) or not boxes:
        return out
    if light_pos is not None:
        d = light_pos - points
        tmax: np.ndarray | float = 1.0
    else:
        d = to_light_dir
        tmax = np.inf
    for c, R, h in boxes:
        r2 = float(h @ h) * 1.05 + 1e-6
        idx = np.flatnonzero(~out)
        if not idx.size:
            break
        # cheap cylinder prefilter around the ray from the box centre towards the light
        w = points[idx] - c
        if light_pos is None:
            L = np.asarray(to_light_dir, float)
            proj = w @ L
            cand = (proj < 0) & ((w * w).sum(axis=1) - proj * proj < r2)
        else:
            cand = np.ones(idx.size, bool)
        idx = idx[cand]
        if not idx.size:
            continue
        dd = d[idx] if np.ndim(d) == 2 else d
        hit = ray_hits_box(points[idx], dd, c, R, h, tmax)
        out[idx[hit]] = True
    return out


def upsample_mask(mask: np.ndarray, stride: int, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour upsampling of a strided mask back to full resolution."""
    if stride == 1:
        return mask
    return np.repeat(np.repeat(mask, stride, axis=0), stride, axis=1)[: shape[0], : shape[1]]
