"""Driving trajectories on a street grid.

A route is a random walk over the grid's intersections, driven in the right-hand lane with
filleted turns, stops at some intersections, and an acceleration-limited speed profile.
Everything is a deterministic function of the generator passed in, so the pose at frame i
depends only on (seed, environment, session index, i).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DS = 0.1  # arc-length sampling of the route (m)


@dataclass(frozen=True)
class GridSpec:
    """Street grid: n x n intersections `pitch` metres apart, roads `road_w` wide."""

    n: int
    pitch: float
    road_w: float
    lane_offset: float  # distance of the driven lane centre right of the road centre line

    def node_xy(self, i: int, j: int) -> np.ndarray:
        return np.array([i * self.pitch, j * self.pitch], float)


@dataclass
class Route:
    """Dense lane-centre path with its time parametrisation."""

    s: np.ndarray  # (M,) arc length
    xy: np.ndarray  # (M,2)
    yaw: np.ndarray  # (M,) heading, unwrapped
    t_knots: np.ndarray  # time knots
    s_knots: np.ndarray  # arc length at t_knots
    vib_phase: np.ndarray  # phases for the camera's small pitch/roll vibration
    turn_s: list[tuple[float, float, bool]]  # (start, end, fast) arc-length spans of turns

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def s_at(self, t: float | np.ndarray) -> np.ndarray:
        return np.interp(t, self.t_knots, self.s_knots)

    def point_at(self, s: float | np.ndarray, lateral: float = 0.0,
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(xy, yaw) at arc length s, shifted `lateral` metres to the left of the lane."""
        s = np.clip(s, 0.0, self.length)
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        yaw = np.interp(s, self.s, self.yaw)
        xy = np.stack([x - lateral * np.sin(yaw), y + lateral * np.cos(yaw)], axis=-1)
        return xy, yaw

    def rig_pose(self, t: float, height: float) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation (body x forward, y left, z up) of the rig at time t."""
        s = float(self.s_at(t))
        xy, yaw = self.point_at(s)
        ph = self.vib_phase
        pitch = (0.004 * np.sin(2 * np.pi * 1.3 * t + ph[0])
                 + 0.002 * np.sin(2 * np.pi * 3.1 * t + ph[1]))
        roll = 0.003 * np.sin(2 * np.pi * 0.9 * t + ph[2])
        dz = 0.01 * np.sin(2 * np.pi * 1.7 * t + ph[3])
        return np.array([xy[0], xy[1], height + dz]), rot_zyx(float(yaw), pitch, roll)


def rot_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cz, sz = np.cos(yaw), np.sin(yaw)
    cy, sy = np.cos(pitch), np.sin(pitch)
    cx, sx = np.cos(roll), np.sin(roll)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


_DIRS = [(1, 0), (0, 1), (-1, 0), (0, -1)]


def _random_walk(grid: GridSpec, rng: np.random.Generator, n_edges: int,
                 force_turn_by: int, straight_weight: float = 0.45) -> list[tuple[int, int]]:
    """Node sequence of a walk without U-turns; a turn is forced within `force_turn_by` edges."""
    n = grid.n
    i, j = int(rng.integers(1, n - 1)), int(rng.integers(1, n - 1))
    d = int(rng.integers(0, 4))
    nodes = [(i, j)]
    since_turn = 0
    for _ in range(n_edges):
        opts = []
        for k, name in ((d, "straight"), ((d + 1) % 4, "left"), ((d + 3) % 4, "right")):
            ni, nj = i + _DIRS[k][0], j + _DIRS[k][1]
            if 0 <= ni < n and 0 <= nj < n:
                opts.append((k, name))
        if not opts:  # dead end cannot happen on a full grid with n >= 2, but be safe
            k = (d + 2) % 4
            opts = [(k, "uturn")]
        turn_w = (1.0 - straight_weight) / 2
        weights = np.array([straight_weight if nm == "straight" else turn_w for _, nm in opts])
        if since_turn >= force_turn_by and len(opts) > 1:
            weights = np.array([0.0 if nm == "straight" else 1.0 for _, nm in opts])
        k, name = opts[int(rng.choice(len(opts), p=weights / weights.sum()))]
        since_turn = 0 if name != "straight" else since_turn + 1
        d = k
        i, j = i + _DIRS[k][0], j + _DIRS[k][1]
        nodes.append((i, j))
    return nodes


#: a car's comfortable lateral acceleration in a turn (m/s^2)
LAT_ACC = 2.0
#: kerb clearance kept by a right turn's arc at the inner corner (m)
KERB_MARGIN = 1.5
#: Gaussian smoothing of the lane-centre path (m): curvature ramps in and out of a turn
#: (a clothoid-like transition) instead of stepping, so the yaw rate is smooth
SMOOTH_SIGMA_M = 2.0


def turn_radius(grid: GridSpec, left: bool) -> float:
    """Radius of an ordinary 90-degree turn that stays on the road.

    A right turn's arc passes the inner kerb corner at r - sqrt(2)(r + off - w/2); keeping
    KERB_MARGIN there bounds r. A left turn sweeps across the junction, so it can be wider.
    """
    hw, off = grid.road_w / 2, grid.lane_offset
    if left:
        return hw + off + 2.0
    r_max = (np.sqrt(2.0) * (hw - off) - KERB_MARGIN) / (np.sqrt(2.0) - 1.0)
    return float(np.clip(r_max, 3.0, 10.0))


def _smooth_path(xy: np.ndarray, sigma_m: float) -> np.ndarray:
    """Gaussian-smooth a densely sampled path, endpoints held (edge padding)."""
    k = int(np.ceil(3 * sigma_m / DS))
    if k < 1 or len(xy) < 3:
        return xy
    w = np.exp(-0.5 * (np.arange(-k, k + 1) * DS / sigma_m) ** 2)
    w /= w.sum()
    pad = np.pad(xy, ((k, k), (0, 0)), mode="edge")
    return np.stack([np.convolve(pad[:, c], w, mode="valid") for c in range(2)], axis=1)


@dataclass
class _Path:
    """The route's centre line as it is laid down: samples every DS metres, each with
    its speed limit and whether it belongs to a fast (stress) turn."""

    xs: list[np.ndarray] = field(default_factory=list)
    vmax: list[np.ndarray] = field(default_factory=list)
    fast_mask: list[np.ndarray] = field(default_factory=list)
    stops: list[tuple[int, float]] = field(default_factory=list)  # (sample, dwell s)
    turn_spans: list[tuple[float, float, bool]] = field(default_factory=list)
    s_len: float = 0.0

    def samples(self) -> int:
        return sum(len(x) for x in self.xs)

    def add_line(self, a: np.ndarray, b: np.ndarray, v: float) -> None:
        seg = np.linalg.norm(b - a)
        m = max(2, int(np.ceil(seg / DS)))
        tt = np.linspace(0, 1, m, endpoint=False)
        self.xs.append(a + tt[:, None] * (b - a))
        self.vmax.append(np.full(m, v))
        self.fast_mask.append(np.zeros(m, bool))
        self.s_len += seg

    def add_arc(self, t1: np.ndarray, d1: np.ndarray, radius: float, left: bool,
                v_turn: float, fast: bool) -> None:
        """A quarter circle from ``t1`` (heading ``d1``), turning left or right."""
        normal = np.array([-d1[1], d1[0]]) * (1 if left else -1)
        centre = t1 + radius * normal
        a0 = np.arctan2(t1[1] - centre[1], t1[0] - centre[0])
        arc_len = radius * np.pi / 2
        m = max(2, int(np.ceil(arc_len / DS)))
        ang = a0 + (1 if left else -1) * np.linspace(0, np.pi / 2, m, endpoint=False)
        self.xs.append(centre + radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1))
        self.vmax.append(np.full(m, v_turn))
        self.fast_mask.append(np.full(m, fast))
        self.turn_spans.append((self.s_len, self.s_len + arc_len, fast))
        self.s_len += arc_len


def _right(d: np.ndarray) -> np.ndarray:
    return np.array([d[1], -d[0]])


def _lay_path(grid: GridSpec, rng: np.random.Generator, pts: list[np.ndarray],
              fast_turns: bool, min_speed: float, max_speed: float,
              stop_probability: float) -> _Path:
    """Drive the lane along the grid nodes ``pts``: straight through an intersection,
    a car's turn (or a fast stress turn) at a corner, a stop before some turns."""
    dirs = [(pts[k + 1] - pts[k]) / np.linalg.norm(pts[k + 1] - pts[k])
            for k in range(len(pts) - 1)]
    off = grid.lane_offset
    cur = pts[0] + 0.5 * (pts[1] - pts[0]) + off * _right(dirs[0])  # mid-block start
    path = _Path()
    cruise = float(rng.uniform(min_speed, max_speed))
    first_fast = True
    for k in range(1, len(pts) - 1):
        d1, d2 = dirs[k - 1], dirs[k]
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        corner = pts[k] + off * _right(d1)
        if abs(cross) > 0.5:
            corner = corner + off * _right(d2)
        if abs(cross) < 0.5:  # straight through the intersection
            path.add_line(cur, corner, cruise)
            cur = corner
            cruise = float(np.clip(cruise + rng.normal(0, 1.5), min_speed, max_speed))
            continue
        left = cross > 0
        fast = fast_turns and (first_fast or rng.random() < 0.6)
        first_fast = first_fast and not fast
        radius = (3.0 if left else 2.5) if fast else turn_radius(grid, left)
        t1 = corner - radius * d1
        path.add_line(cur, t1, cruise)
        if not fast and rng.random() < stop_probability:
            path.stops.append((path.samples() - int(6.0 / DS), float(rng.uniform(1.0, 3.0))))
        v_turn = min(max_speed, 7.0) if fast else min(cruise, np.sqrt(LAT_ACC * radius))
        path.add_arc(t1, d1, radius, left, v_turn, fast)
        cur = corner + radius * d2
        cruise = float(rng.uniform(min_speed, max_speed))
    path.add_line(cur, pts[-1] + off * _right(dirs[-1]), cruise)
    return path


def _curve_limited(xy: np.ndarray, s: np.ndarray, v: np.ndarray, fast_pts: np.ndarray,
                   max_yaw_rate_deg_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The heading along the smoothed path, and the speed limits capped by its curvature
    (lateral acceleration and yaw rate), except on fast stress turns."""
    tang = np.gradient(xy, axis=0)
    yaw = np.unwrap(np.arctan2(tang[:, 1], tang[:, 0]))
    ds = np.maximum(np.gradient(s), 1e-6)
    kappa = np.abs(np.gradient(yaw) / ds)
    omega = np.radians(max_yaw_rate_deg_s)
    with np.errstate(divide="ignore"):
        v_curve = np.minimum(np.sqrt(LAT_ACC / kappa), omega / kappa)
    return yaw, np.where(fast_pts, v, np.minimum(v, v_curve))


def _speed_profile(v: np.ndarray, seg: np.ndarray, stops: list[tuple[int, float]],
                   start_speed: float) -> np.ndarray:
    """Acceleration-limited speeds with full stops (in place on ``v``)."""
    for idx, _ in stops:
        if 0 < idx < len(v):
            v[idx] = 0.0
    acc, dec = 1.5, 2.5
    v[0] = min(v[0], start_speed)  # from rest by default: SLAM initialises on a slow start
    for k in range(1, len(v)):
        v[k] = min(v[k], np.sqrt(v[k - 1] ** 2 + 2 * acc * seg[k - 1]))
    for k in range(len(v) - 2, -1, -1):
        v[k] = min(v[k], np.sqrt(v[k + 1] ** 2 + 2 * dec * seg[k]))
    return v


def _time_knots(t: np.ndarray, s: np.ndarray, stops: list[tuple[int, float]]
                ) -> tuple[np.ndarray, np.ndarray]:
    """(time, arc length) knots, with each stop's dwell as a flat step."""
    t_knots, s_knots = [t[0]], [s[0]]
    dwell = {idx: dw for idx, dw in stops}
    shift = 0.0
    for k in range(1, len(t)):
        t_knots.append(t[k] + shift)
        s_knots.append(s[k])
        if k in dwell:
            shift += dwell[k]
            t_knots.append(t[k] + shift)
            s_knots.append(s[k])
    return np.array(t_knots), np.array(s_knots)


def plan_route(grid: GridSpec, rng: np.random.Generator, duration_s: float, fast_turns: bool,
               min_speed: float = 3.0, max_speed: float = 8.0,
               max_yaw_rate_deg_s: float = 28.0, straight_weight: float = 0.45,
               stop_probability: float = 0.3, start_speed: float = 0.0) -> Route:
    """Plan a route long enough for `duration_s` seconds of driving.

    Ordinary turns obey a car's limits (lateral acceleration LAT_ACC, yaw rate at most
    `max_yaw_rate_deg_s`); only a fast-turn stress session takes tight turns at speed.
    """
    need = duration_s * max_speed + 2 * grid.pitch
    n_edges = int(np.ceil(need / grid.pitch)) + 2
    force = 1 if fast_turns else (2 if straight_weight < 0.6 else 2 * grid.n)
    nodes = _random_walk(grid, rng, n_edges, force, straight_weight)
    path = _lay_path(grid, rng, [grid.node_xy(*nd) for nd in nodes], fast_turns,
                     min_speed, max_speed, stop_probability)
    xy = _smooth_path(np.concatenate(path.xs), SMOOTH_SIGMA_M)
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    yaw, v = _curve_limited(xy, s, np.concatenate(path.vmax), np.concatenate(path.fast_mask),
                            max_yaw_rate_deg_s)
    v = _speed_profile(v, seg, path.stops, start_speed)
    vm = np.maximum(0.5 * (v[1:] + v[:-1]), 0.05)
    t_knots, s_knots = _time_knots(np.concatenate([[0.0], np.cumsum(seg / vm)]), s, path.stops)
    return Route(s=s, xy=xy, yaw=yaw, t_knots=t_knots, s_knots=s_knots,
                 vib_phase=rng.uniform(0, 2 * np.pi, 4), turn_s=path.turn_spans)
