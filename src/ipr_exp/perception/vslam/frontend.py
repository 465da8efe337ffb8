"""ORB front end: a scale pyramid with grid bucketing and stereo matching along rectified rows.

Grid bucketing keeps features spread over the image (as ORB-SLAM's per-cell FAST does), and
the per-cell budget is where introspection-aware extraction plugs in: with a cost map, cells
the introspection function predicts to be unreliable get fewer features.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Annotated

import cv2
import numpy as np

from ipr_exp.contracts.ranges import Count, Fraction, Positive, Range, Size

#: ORB-SLAM2's descriptor thresholds: TH_HIGH for matching, their mean for stereo
TH_HIGH = 100
TH_STEREO = 75
#: ORB-SLAM2's ComputeStereoMatches: right keypoints within this many pyramid-scaled pixels
#: of the left one's row are candidates, and a match whose SAD exceeds this multiple of the
#: median SAD is dropped (its 1.5 x 1.4)
ROW_BAND_PX = 2.0
SAD_MEDIAN_FACTOR = 1.5 * 1.4
#: cornerSubPix: half window (a 5x5 window), criteria, and the farthest a refinement may move
SUBPIX_HALF_WINDOW = (2, 2)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 10, 0.03)
SUBPIX_MAX_SHIFT_PX = 1.0


@dataclass
class FrontendConfig:
    """Extraction and stereo-matching settings (pixels are at the image's own resolution)."""

    n_features: Count = 1000
    scale_factor: Annotated[float, Range(1.01, 4)] = 1.2
    n_levels: Annotated[int, Range(1, 16)] = 8
    patch_size: Count = 31
    fast_threshold: Size = 7
    cell_px: Count = 40
    max_disparity_px: Positive = 128.0
    min_disparity_px: Positive = 0.5
    subpixel_window: Size = 5
    subpixel_search: Size = 5
    max_depth_baselines: Positive = 120.0
    stereo_ratio: Fraction = 0.9
    subpixel_corners: bool = True
    introspection_aware: bool = False


@dataclass
class StereoFeatures:
    """Features of one stereo frame; ``u_right`` is NaN where no stereo match was found."""

    uv: np.ndarray  # (N, 2) float64 left keypoints
    octave: np.ndarray  # (N,) int
    desc: np.ndarray  # (N, 32) uint8
    u_right: np.ndarray  # (N,) float64
    depth: np.ndarray  # (N,) float64, NaN without stereo
    response: np.ndarray  # (N,) float32

    def __len__(self) -> int:
        return int(self.uv.shape[0])

    @property
    def has_stereo(self) -> np.ndarray:
        return np.isfinite(self.u_right)

    def subset(self, idx: np.ndarray) -> StereoFeatures:
        return StereoFeatures(self.uv[idx], self.octave[idx], self.desc[idx], self.u_right[idx],
                              self.depth[idx], self.response[idx])

    @staticmethod
    def empty() -> StereoFeatures:
        return StereoFeatures(np.zeros((0, 2)), np.zeros(0, int), np.zeros((0, 32), np.uint8),
                              np.zeros(0), np.zeros(0), np.zeros(0, np.float32))


_POOL: ThreadPoolExecutor | None = None


def _detector_pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="orb-right")
    return _POOL


def to_gray(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All-pairs Hamming distances (len(a), len(b)) of 32-byte descriptors, as int32."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), np.int32)
    A = np.ascontiguousarray(a).view(np.uint64)
    B = np.ascontiguousarray(b).view(np.uint64)
    d = np.zeros((len(a), len(b)), np.int32)
    for k in range(A.shape[1]):
        d += np.bitwise_count(A[:, k:k + 1] ^ B[None, :, k])
    return d


def hamming_pairs(a: np.ndarray, b: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Hamming distances of the candidate pairs (a[i], b[j]) only."""
    A = np.ascontiguousarray(a).view(np.uint64)
    B = np.ascontiguousarray(b).view(np.uint64)
    return np.bitwise_count(A[i] ^ B[j]).sum(axis=1).astype(np.int32)


def row_band_pairs(v_left: np.ndarray, v_right: np.ndarray,
                   band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (i, j) with |v_left[i] - v_right[j]| <= band[i], without an N x M matrix."""
    order = np.argsort(v_right, kind="stable")
    vs = v_right[order]
    lo = np.searchsorted(vs, v_left - band, side="left")
    hi = np.searchsorted(vs, v_left + band, side="right")
    counts = np.maximum(hi - lo, 0)
    i = np.repeat(np.arange(len(v_left)), counts)
    starts = np.repeat(lo - np.r_[0, np.cumsum(counts)[:-1]], counts)
    j = order[np.arange(counts.sum()) + starts]
    return i, j


def best_per_row(i: np.ndarray, j: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, ...]:
    """For each distinct row i, the candidate j with the smallest distance."""
    return best_two_per_row(i, j, d)[:3]


def best_two_per_row(i: np.ndarray, j: np.ndarray,
                     d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each distinct row's best candidate and distance, plus its second-best distance (256,
    above any Hamming distance of 256-bit descriptors, when it has only one)."""
    if len(i) == 0:
        return i, j, d, d
    order = np.lexsort((d, i))
    i, j, d = i[order], j[order], d[order]
    first = np.flatnonzero(np.r_[True, i[1:] != i[:-1]])
    nxt = np.minimum(first + 1, len(i) - 1)
    d2 = np.where((first + 1 < len(i)) & (i[nxt] == i[first]), d[nxt], 256)
    return i[first], j[first], d[first], d2


def unique_targets(i: np.ndarray, j: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, ...]:
    """Resolve matches sharing a target j: keep the one with the smallest distance."""
    if len(i) == 0:
        return i, j, d
    order = np.lexsort((d, j))
    i, j, d = i[order], j[order], d[order]
    first = np.flatnonzero(np.r_[True, j[1:] != j[:-1]])
    return i[first], j[first], d[first]


def refine_corners(gray: np.ndarray, uv: np.ndarray,
                   max_shift_px: float = SUBPIX_MAX_SHIFT_PX) -> np.ndarray:
    """Sub-pixel corner positions (OpenCV's cornerSubPix, 5x5 window). FAST gives integer
    pixels, and at low resolution their quantisation noise is what limits the pose; a
    refinement that wanders further than ``max_shift_px`` (no corner there) is not used."""
    if len(uv) == 0:
        return uv
    pts = np.ascontiguousarray(uv, np.float32).reshape(-1, 1, 2)
    ref = cv2.cornerSubPix(gray, pts.copy(), SUBPIX_HALF_WINDOW, (-1, -1),
                           SUBPIX_CRITERIA).reshape(-1, 2)
    moved = np.linalg.norm(ref - uv, axis=1)
    h, w = gray.shape
    ok = (moved <= max_shift_px) & np.all(np.isfinite(ref), axis=1) & \
        (ref[:, 0] >= 0) & (ref[:, 0] <= w - 1) & (ref[:, 1] >= 0) & (ref[:, 1] <= h - 1)
    return np.where(ok[:, None], ref.astype(np.float64), uv)


def cell_budgets(shape: tuple[int, int], cell_px: int, n_features: int,
                 costmap: np.ndarray | None) -> np.ndarray:
    """Per-cell feature budgets: uniform, or proportional to mean predicted reliability 1 - c."""
    h, w = shape
    ny, nx = max(1, -(-h // cell_px)), max(1, -(-w // cell_px))
    weight = np.ones((ny, nx))
    if costmap is not None:
        c = cv2.resize(np.asarray(costmap, np.float32), (nx, ny), interpolation=cv2.INTER_AREA)
        weight = np.clip(1.0 - c, 0.0, 1.0)
    total = weight.sum()
    if total <= 0:
        weight = np.ones((ny, nx))
        total = weight.sum()
    return np.ceil(n_features * weight / total).astype(int)


class OrbFrontend:
    """Extracts bucketed ORB features from the left image and matches them in the right."""

    def __init__(self, cfg: FrontendConfig) -> None:
        self.cfg = cfg
        self.orb = cv2.ORB_create(
            nfeatures=int(cfg.n_features * 2), scaleFactor=cfg.scale_factor,
            nlevels=cfg.n_levels, edgeThreshold=cfg.patch_size, patchSize=cfg.patch_size,
            fastThreshold=cfg.fast_threshold)
        self.orb_right = cv2.ORB_create(
            nfeatures=int(cfg.n_features * 2), scaleFactor=cfg.scale_factor,
            nlevels=cfg.n_levels, edgeThreshold=cfg.patch_size, patchSize=cfg.patch_size,
            fastThreshold=cfg.fast_threshold)
        self.scales = cfg.scale_factor ** np.arange(cfg.n_levels)

    # ---------------------------------------------------------------------------- extraction

    def _detect(self, orb: cv2.ORB, gray: np.ndarray) -> tuple[np.ndarray, ...]:
        kps, desc = orb.detectAndCompute(gray, None)
        if desc is None or not kps:
            return (np.zeros((0, 2)), np.zeros(0, int), np.zeros((0, 32), np.uint8),
                    np.zeros(0, np.float32))
        uv = np.array([k.pt for k in kps], np.float64)
        octave = np.array([k.octave for k in kps], int)
        resp = np.array([k.response for k in kps], np.float32)
        return uv, octave, desc, resp

    def _bucket(self, uv: np.ndarray, resp: np.ndarray, shape: tuple[int, int],
                costmap: np.ndarray | None) -> np.ndarray:
        """Indices kept: the strongest features of each grid cell, up to its budget; budget
        left unused by empty cells (sky, blank walls) goes to the strongest remaining
        features anywhere (ORB-SLAM2's octree distribution also fills up to its total)."""
        cell = self.cfg.cell_px
        use_cost = costmap if self.cfg.introspection_aware else None
        budget = cell_budgets(shape, cell, self.cfg.n_features, use_cost)
        ny, nx = budget.shape
        cx = np.minimum((uv[:, 0] // cell).astype(int), nx - 1)
        cy = np.minimum((uv[:, 1] // cell).astype(int), ny - 1)
        cid = cy * nx + cx
        order = np.lexsort((-resp, cid))
        sorted_cid = cid[order]
        first = np.searchsorted(sorted_cid, sorted_cid, side="left")
        rank = np.arange(len(order)) - first
        within = rank < budget.reshape(-1)[sorted_cid]
        keep = order[within]
        spare = int(budget.sum() if use_cost is not None else self.cfg.n_features) - len(keep)
        if spare > 0:
            rest = order[~within]
            keep = np.concatenate([keep, rest[np.argsort(-resp[rest], kind="stable")[:spare]]])
        return np.sort(keep)

    def extract(self, left: np.ndarray, right: np.ndarray,
                costmap: np.ndarray | None = None) -> StereoFeatures:
        """Bucketed left features with their sub-pixel right-image column (NaN if unmatched)."""
        gl, gr = to_gray(left), to_gray(right)
        # OpenCV releases the GIL: the right image's ORB runs beside the left one's
        right_kps = _detector_pool().submit(self._detect, self.orb_right, gr)
        uv, octave, desc, resp = self._detect(self.orb, gl)
        if len(uv) == 0:
            right_kps.result()
            return StereoFeatures.empty()
        keep = self._bucket(uv, resp, gl.shape, costmap)
        uv, octave, desc, resp = uv[keep], octave[keep], desc[keep], resp[keep]
        if self.cfg.subpixel_corners:
            uv = refine_corners(gl, uv)
        u_right = self.match_stereo(gl, gr, uv, octave, desc, right_kps.result())
        disp = uv[:, 0] - u_right
        depth = np.full(len(uv), np.nan)
        ok = np.isfinite(disp)
        depth[ok] = self._fb / disp[ok]
        return StereoFeatures(uv, octave, desc, u_right, depth, resp)

    _fb: float = 1.0  # fx * baseline, set by the tracker

    def set_stereo(self, fx: float, baseline: float) -> None:
        """Calibration needed for depth and for the max-depth disparity gate."""
        self._fb = fx * baseline
        self._baseline = baseline

    # ------------------------------------------------------------------------------ stereo

    def match_stereo(self, gl: np.ndarray, gr: np.ndarray, uv: np.ndarray, octave: np.ndarray,
                     desc: np.ndarray, right_kps: tuple[np.ndarray, ...]) -> np.ndarray:
        """Right-image column per left feature: best descriptor along the row band, refined
        by SAD block matching with a parabola fit (ORB-SLAM2's ComputeStereoMatches)."""
        cfg = self.cfg
        u_right = np.full(len(uv), np.nan)
        ruv, roct, rdesc, _ = right_kps  # detected beside the left image (extract)
        if len(ruv) == 0:
            return u_right
        min_disp = max(cfg.min_disparity_px, self._fb / (cfg.max_depth_baselines
                                                          * self._baseline))
        li, ri = row_band_pairs(uv[:, 1], ruv[:, 1], ROW_BAND_PX * self.scales[octave])
        disp = uv[li, 0] - ruv[ri, 0]
        ok = (disp >= min_disp) & (disp <= cfg.max_disparity_px)
        ok &= np.abs(octave[li] - roct[ri]) <= 1
        li, ri = li[ok], ri[ok]
        d = hamming_pairs(desc, rdesc, li, ri)
        li, ri, d, d2 = best_two_per_row(li, ri, d)
        # a match much like the next best along the row is a guess between repetitions
        keep = d < cfg.stereo_ratio * d2
        li, ri, d = unique_targets(li[keep], ri[keep], d[keep])
        good = d <= TH_STEREO
        if not good.any():
            return u_right
        best = np.full(len(uv), -1)
        best[li[good]] = ri[good]
        matched = best >= 0
        idx = np.flatnonzero(matched)
        ur0 = ruv[best[idx], 0]
        refined, sad = self._subpixel(gl, gr, uv[idx], ur0)
        good = np.isfinite(refined) & (uv[idx, 0] - refined >= min_disp)
        if good.any():
            good &= sad <= SAD_MEDIAN_FACTOR * np.median(sad[good])
        u_right[idx[good]] = refined[good]
        return u_right

    _baseline: float = 1.0

    def _subpixel(self, gl: np.ndarray, gr: np.ndarray, uvl: np.ndarray,
                  ur0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """SAD over a (2w+1)^2 window at integer offsets -L..L, then a parabola fit; returns
        the refined right column (NaN when the minimum is at the search border) and the SAD."""
        w, L = self.cfg.subpixel_window, self.cfg.subpixel_search
        pad = w + L + 2
        pl = np.pad(gl.astype(np.float32), pad, mode="edge")
        pr = np.pad(gr.astype(np.float32), pad, mode="edge")
        r = np.rint(uvl[:, 1]).astype(int) + pad
        cl = np.rint(uvl[:, 0]).astype(int) + pad
        cr = np.rint(ur0).astype(int) + pad
        h, wd = pl.shape
        r = np.clip(r, w, h - w - 1)
        cl = np.clip(cl, w, wd - w - 1)
        cr = np.clip(cr, w + L + 1, wd - w - L - 2)
        off = np.arange(-w, w + 1)
        rows = r[:, None, None] + off[None, :, None]
        patch_l = pl[rows, cl[:, None, None] + off[None, None, :]]
        patch_l = patch_l - patch_l[:, w:w + 1, w:w + 1]
        sads = np.empty((len(r), 2 * L + 1), np.float32)
        # one gather of the right strip spanning every offset; each offset's window is then
        # a view of it (a gather per offset cost ~3 ms per 640 px frame)
        strip = pr[rows, (cr - L - w)[:, None, None] + np.arange(2 * (w + L) + 1)[None, None, :]]
        for k in range(2 * L + 1):
            patch_r = strip[:, :, k:k + 2 * w + 1]
            patch_r = patch_r - patch_r[:, w:w + 1, w:w + 1]
            sads[:, k] = np.abs(patch_l - patch_r).sum(axis=(1, 2))
        k = np.argmin(sads, axis=1)
        inner = (k > 0) & (k < 2 * L)
        kc = np.clip(k, 1, 2 * L - 1)
        n = np.arange(len(k))
        d1, d2, d3 = sads[n, kc - 1], sads[n, kc], sads[n, kc + 1]
        denom = 2.0 * (d1 + d3 - 2.0 * d2)
        delta = np.where(np.abs(denom) > 1e-9, (d1 - d3) / np.where(denom == 0, 1, denom), 0.0)
        inner &= np.abs(delta) < 1.0
        # the left window sits at the rounded column; keypoints of coarser octaves have
        # fractional columns, so the match is moved by the same fraction to keep the
        # disparity the one SAD measured (ORB-SLAM2 works at the octave's own integer grid)
        out = (cr - pad + (k - L) + delta).astype(np.float64) + (uvl[:, 0] - np.rint(uvl[:, 0]))
        out[~inner] = np.nan
        return out, d2
