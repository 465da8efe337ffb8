"""IVOA obstacle detection on a depth image: the task that depth errors matter for.

A depth image (from SGBM, the supervisory sensor or ground truth) becomes a point cloud
in the robot frame; pixels higher than ``obstacle_height_m`` above the ground plane (or
lower than ``-obstacle_height_m``: holes, kerbs going down) are obstacle pixels. An
image patch is an obstacle when more than ``patch_obstacle_frac`` of its pixels are,
and its obstacle distance is the smallest horizontal range among them (REFERENCE.md
section 4). Points farther than ``max_range_m`` are out of range and never obstacles.

Frames: the camera uses OpenCV axes (x right, y down, z forward) and sits level at
``camera_height_m`` above a flat road, as the simulator's left camera does. The robot
frame has x forward, y left, z up, origin on the ground below the camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from ipr_exp.contracts.ranges import Count, Fraction, Positive, Range

#: Original IVOA patch geometry: 50 px patches at a 30 px stride on 960x600 images.
REF_PATCH_SIZE, REF_PATCH_STRIDE, REF_SIZE = 50, 30, (960, 600)


@dataclass(frozen=True)
class PatchGrid:
    """Square patches on a regular grid fully inside a ``width`` x ``height`` image."""

    width: int
    height: int
    size: int
    stride: int

    @classmethod
    def scaled(cls, width: int, height: int, size_px: int = REF_PATCH_SIZE,
               stride_px: int = REF_PATCH_STRIDE,
               ref_size: tuple[int, int] = REF_SIZE) -> PatchGrid:
        """The reference geometry scaled by sqrt(image area / reference area).

        The area ratio keeps the patch count per image close to the original for any
        aspect ratio (our 4:3 images against the original 16:10).
        """
        s = float(np.sqrt(width * height / (ref_size[0] * ref_size[1])))
        size = max(4, int(round(size_px * s)))
        stride = max(2, int(round(stride_px * s)))
        return cls(width, height, min(size, width, height), stride)

    def to_array(self) -> np.ndarray:
        """The grid as the label stage stores it (``grid`` in ``label/<split>/*.npz``)."""
        return np.array([self.width, self.height, self.size, self.stride])

    @classmethod
    def from_array(cls, values: np.ndarray) -> PatchGrid:
        """The grid :meth:`to_array` stored."""
        width, height, size, stride = (int(v) for v in values)
        return cls(width, height, size, stride)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of patches."""
        return ((self.height - self.size) // self.stride + 1,
                (self.width - self.size) // self.stride + 1)

    def __len__(self) -> int:
        r, c = self.shape
        return r * c

    @property
    def boxes(self) -> np.ndarray:
        """(P, 4) int boxes ``u0, v0, u1, v1`` (exclusive ends), row-major."""
        r, c = self.shape
        v0, u0 = np.meshgrid(np.arange(r) * self.stride, np.arange(c) * self.stride,
                             indexing="ij")
        u0, v0 = u0.ravel(), v0.ravel()
        return np.stack([u0, v0, u0 + self.size, v0 + self.size], axis=1)

    def windows(self, arr: np.ndarray) -> np.ndarray:
        """(P, size*size) view of ``arr`` (HxW) per patch, no copy of the image."""
        if arr.shape[:2] != (self.height, self.width):
            raise ValueError(f"array is {arr.shape[1]}x{arr.shape[0]} but the patch grid is "
                             f"for {self.width}x{self.height}")
        w = np.lib.stride_tricks.sliding_window_view(arr, (self.size, self.size), axis=(0, 1))
        w = w[::self.stride, ::self.stride]
        r, c = self.shape
        return w[:r, :c].reshape(r * c, -1)

    def context_size(self, context: float) -> int:
        """Side of the window ``context`` times the patch, centred on it (same parity)."""
        side = max(self.size, int(round(self.size * float(context))))
        return side + ((side - self.size) % 2)

    def crops(self, image: np.ndarray) -> np.ndarray:
        """(P, size, size, C) image patches."""
        if image.shape[:2] != (self.height, self.width):
            raise ValueError(f"image is {image.shape[1]}x{image.shape[0]} but the patch "
                             f"grid is for {self.width}x{self.height}")
        r, c = self.shape
        w = np.lib.stride_tricks.sliding_window_view(
            image, (self.size, self.size), axis=(0, 1))[::self.stride, ::self.stride][:r, :c]
        # sliding_window_view puts the window axes last: (r, c, C, s, s)
        return np.ascontiguousarray(w.reshape(r * c, *w.shape[2:]).transpose(0, 2, 3, 1))

    def centres(self) -> np.ndarray:
        """(P, 2) float32 patch centres as fractions of the image width and height."""
        b = self.boxes.astype(np.float32)
        return np.stack([(b[:, 0] + b[:, 2]) / 2 / self.width,
                         (b[:, 1] + b[:, 3]) / 2 / self.height], axis=1)


def check_depth(depth: np.ndarray, shape: tuple[int, int], what: str) -> np.ndarray:
    """A HxW float depth map of the expected size; non-finite or <= 0 become NaN."""
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.shape != tuple(shape):
        raise ValueError(f"{what}: depth map has shape {depth.shape}, expected "
                         f"{tuple(shape)} (the left image size)")
    depth = depth.astype(np.float32, copy=True)
    with np.errstate(invalid="ignore"):
        depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
    return depth


@dataclass
class ObstacleGrid:
    """Top-down grid in front of the robot: 1 occupied, 0 free (ground seen), -1 unknown.

    Row i covers forward range [i, i+1) * cell_m; column j covers lateral offset
    ``(j - cols/2) * cell_m`` (left is positive y, drawn on the left).
    """

    cells: np.ndarray
    cell_m: float


class ObstacleDetector:
    """Point cloud, obstacle pixels, per-patch obstacle distance and an obstacle grid."""

    def __init__(self, camera_height_m: Positive = 1.6, obstacle_height_m: Positive = 0.3,
                 max_range_m: Positive = 10.0, patch_obstacle_frac: Fraction = 0.05,
                 patch_size_px: Count = REF_PATCH_SIZE, patch_stride_px: Count = REF_PATCH_STRIDE,
                 patch_ref_size: Annotated[tuple[int, int] | list[int], Range(1)] = REF_SIZE,
                 grid_cell_m: Positive = 0.5, grid_width_m: Positive = 10.0) -> None:
        if camera_height_m <= 0:
            raise ValueError(f"obstacles.camera_height_m must be positive, got {camera_height_m}")
        self.camera_height_m = float(camera_height_m)
        self.obstacle_height_m = float(obstacle_height_m)
        self.max_range_m = float(max_range_m)
        self.patch_obstacle_frac = float(patch_obstacle_frac)
        self.patch_size_px, self.patch_stride_px = int(patch_size_px), int(patch_stride_px)
        self.patch_ref_size = (int(patch_ref_size[0]), int(patch_ref_size[1]))
        self.grid_cell_m, self.grid_width_m = float(grid_cell_m), float(grid_width_m)

    def patch_grid(self, width: int, height: int) -> PatchGrid:
        return PatchGrid.scaled(width, height, self.patch_size_px, self.patch_stride_px,
                                self.patch_ref_size)

    def point_cloud(self, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(H, W, 3) points in the robot frame (x forward, y left, z up); NaN where invalid."""
        depth = np.asarray(depth, dtype=np.float32)
        h, w = depth.shape
        u = np.arange(w, dtype=np.float32)[None, :]
        v = np.arange(h, dtype=np.float32)[:, None]
        x_cam = (u - K[0, 2]) / K[0, 0] * depth
        y_cam = (v - K[1, 2]) / K[1, 1] * depth
        return np.stack([depth, -x_cam, self.camera_height_m - y_cam], axis=-1)

    def obstacles(self, depth: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle mask, horizontal range) per pixel; out-of-range points are no obstacle."""
        pts = self.point_cloud(depth, K)
        rng = np.hypot(pts[..., 0], pts[..., 1])
        with np.errstate(invalid="ignore"):
            mask = (np.abs(pts[..., 2]) > self.obstacle_height_m) & (rng <= self.max_range_m)
        return mask, rng

    def patch_distances(self, depth: np.ndarray, K: np.ndarray,
                        grid: PatchGrid | None = None) -> np.ndarray:
        """(P,) obstacle distance per patch: min range of its obstacle pixels, NaN = none."""
        depth = np.asarray(depth)
        grid = grid or self.patch_grid(depth.shape[1], depth.shape[0])
        mask, rng = self.obstacles(depth, K)
        m = grid.windows(mask)
        is_obstacle = m.mean(axis=1) > self.patch_obstacle_frac
        r = np.where(m, grid.windows(rng), np.inf).min(axis=1)
        return np.where(is_obstacle, r, np.nan).astype(np.float32)

    def grid(self, depth: np.ndarray, K: np.ndarray) -> ObstacleGrid:
        """The obstacle grid in front of the robot, out to ``max_range_m``."""
        pts = self.point_cloud(depth, K)
        mask, rng = self.obstacles(depth, K)
        n_fwd = int(np.ceil(self.max_range_m / self.grid_cell_m))
        n_lat = int(np.ceil(self.grid_width_m / self.grid_cell_m))
        cells = np.full((n_fwd, n_lat), -1, dtype=np.int8)
        valid = np.isfinite(rng) & (rng <= self.max_range_m)
        i = np.floor(pts[..., 0] / self.grid_cell_m)
        j = np.floor(n_lat / 2 - pts[..., 1] / self.grid_cell_m)
        with np.errstate(invalid="ignore"):
            inside = valid & (i >= 0) & (i < n_fwd) & (j >= 0) & (j < n_lat)
        ii, jj = i[inside].astype(int), j[inside].astype(int)
        occ = mask[inside]
        cells[ii[~occ], jj[~occ]] = 0
        cells[ii[occ], jj[occ]] = 1
        return ObstacleGrid(cells=cells, cell_m=self.grid_cell_m)
