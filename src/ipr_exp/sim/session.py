"""One simulated session: route, scene, per-frame state and rendering of all sensor streams."""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import mujoco
import numpy as np

from . import effects
from .config import SimConfig, is_fast_turn_session, is_low_light_session, session_weather
from .rig import (
    REAR_LIGHT_CUTOFF_DEG,
    REAR_LIGHT_DIR,
    REAR_LIGHT_POS,
    ROBOT_BOX_CENTER,
    ROBOT_BOX_HALF,
    T_body_left,
    T_cam_sup,
    intrinsics,
    opencv_intrinsics,
)
from .scene import SceneSpec, build_scene
from .sensors import ground_truth_depth, supervisory_depth
from .styles import grid_for
from .tags import BIT, backproject, geom_lut, shadow_mask, upsample_mask
from .trajectory import Route, plan_route

# purposes of the random streams (part of every seed, so streams never collide)
_MAP, _ROUTE, _SESSION, _FRAME, _REF = 1, 2, 3, 4, 5


def env_code(env: str) -> int:
    """Stable integer for an environment name (no Python hash randomisation)."""
    return zlib.crc32(env.encode()) & 0x7FFFFFFF


def rng_for(seed: int, env: str, session: int, frame: int, purpose: int) -> np.random.Generator:
    """The only source of randomness: seeded by (seed, env, session, frame, purpose)."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, env_code(env), session + 1, frame + 1,
                                  purpose])


@dataclass
class SessionPlan:
    """Everything about a session that does not need rendering."""

    env: str
    index: int
    weather: str
    fast_turns: bool
    low_light: bool
    route: Route
    n_frames: int
    fps: float

    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps


def plan_session(cfg: SimConfig, env: str, index: int, seed: int) -> SessionPlan:
    fast = is_fast_turn_session(cfg, index)
    duration = cfg.frames_per_session / cfg.fps
    route = plan_route(grid_for(env), rng_for(seed, env, index, -1, _ROUTE), duration, fast,
                       cfg.min_speed_mps, cfg.max_speed_mps, cfg.max_yaw_rate_deg_s,
                       cfg.straight_weight, cfg.stop_probability, cfg.start_speed_mps)
    return SessionPlan(env, index, session_weather(cfg, index), fast,
                       is_low_light_session(cfg, index), route, cfg.frames_per_session, cfg.fps)


def rig_matrix(plan: SessionPlan, i: int, height: float) -> np.ndarray:
    """World pose (4x4) of the rig body at frame i."""
    p, R = plan.route.rig_pose(i / plan.fps, height)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def world_left_poses(cfg: SimConfig, plan: SessionPlan) -> np.ndarray:
    """(N,4,4) T_world_leftcam in MuJoCo world coordinates (OpenCV camera axes)."""
    tl = T_body_left(cfg)
    return np.stack([rig_matrix(plan, i, cfg.camera_height_m) @ tl for i in range(plan.n_frames)])


def relative_poses(T: np.ndarray) -> np.ndarray:
    """Express poses in the first pose's frame (first pose becomes identity)."""
    inv0 = np.linalg.inv(T[0])
    out = inv0[None] @ T
    out[0] = np.eye(4)
    return out


def reference_poses(cfg: SimConfig, plan: SessionPlan, seed: int, gt: np.ndarray) -> np.ndarray:
    """Lidar-SLAM stand-in: GT with per-metre random-walk drift and per-frame jitter."""
    rc = cfg.reference
    rng = rng_for(seed, plan.env, plan.index, -1, _REF)
    n = len(gt)
    step = np.r_[0.0, np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)]
    dt = rng.standard_normal((n, 3)) * rc.drift_trans_m_per_sqrt_m * np.sqrt(step)[:, None]
    dt[:, 1] *= 0.3  # less vertical drift (camera y is down)
    dyaw = rng.standard_normal(n) * rc.drift_yaw_rad_per_sqrt_m * np.sqrt(step)
    drift_t, drift_yaw = np.cumsum(dt, axis=0), np.cumsum(dyaw)
    jit_t = rng.standard_normal((n, 3)) * rc.noise_trans_m
    jit_r = rng.standard_normal((n, 3)) * rc.noise_rot_rad
    out = np.empty_like(gt)
    for i in range(n):
        c, s = np.cos(drift_yaw[i]), np.sin(drift_yaw[i])
        Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # yaw about the camera-frame vertical
        T = gt[i].copy()
        T[:3, :3] = Ry @ T[:3, :3]
        T[:3, 3] = Ry @ T[:3, 3] + drift_t[i]
        if i > 0:
            rv = jit_r[i]
            th = np.linalg.norm(rv)
            k = rv / max(th, 1e-12)
            Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            Rj = np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx
            T[:3, :3] = T[:3, :3] @ Rj
            T[:3, 3] += jit_t[i]
        out[i] = T
    out[0] = np.eye(4)
    return out


def _darken(img: np.ndarray, mask: np.ndarray, k: float) -> np.ndarray:
    """Image-space shadow with a soft penumbra: multiply by 1 - k * blurred mask."""
    if not mask.any():
        return img
    import cv2

    soft = cv2.GaussianBlur(mask.astype(np.float32), (5, 5), 1.2)
    return (img.astype(np.float32) * (1.0 - k * soft)[..., None]).clip(0, 255).astype(np.uint8)


def _warp_to_right(mask: np.ndarray, depth: np.ndarray, fb: float) -> np.ndarray:
    """Forward-warp a left-image mask into the right image with disparity fx*b/z."""
    h, w = mask.shape
    v, u = np.nonzero(mask & np.isfinite(depth))
    ur = np.floor(u + 0.5 - fb / depth[v, u]).astype(int)
    ok = (ur >= 0) & (ur < w)
    out = np.zeros_like(mask)
    out[v[ok], ur[ok]] = True
    import cv2

    return cv2.morphologyEx(out.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class SessionSim:
    """Builds the session's MuJoCo model once and renders any frame independently."""

    def __init__(self, cfg: SimConfig, env: str, index: int, seed: int) -> None:
        self.cfg, self.env, self.index, self.seed = cfg, env, index, seed
        self.plan = plan_session(cfg, env, index, seed)
        rngs = {"map": rng_for(seed, env, -1, -1, _MAP),
                "session": rng_for(seed, env, index, -1, _SESSION)}
        self.spec: SceneSpec = build_scene(cfg, env, seed, index, self.plan.route,
                                           self.plan.weather, self.plan.low_light, rngs)
        self.model = mujoco.MjModel.from_xml_string(self.spec.xml, self.spec.assets)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.cam = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, n)
                    for n in ("left", "right", "sup")}
        self.K = intrinsics(cfg.width, cfg.height, cfg.fovy_deg)
        sc = cfg.supervisory
        self.K_sup = intrinsics(sc.width, sc.height, sc.fovy_deg)
        self.T_cam_sup = T_cam_sup(cfg)
        self.T_body_left = T_body_left(cfg)

        def gid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)

        self.lut = geom_lut(m.ngeom, {gid(n): b for n, b in self.spec.geom_tags.items()})
        self.albedo = np.full(m.ngeom + 1, 1.0)
        for n, a in self.spec.geom_albedo.items():
            self.albedo[gid(n) + 1] = a
        self.reflective = np.zeros(m.ngeom + 1, bool)
        for n in self.spec.reflective:
            self.reflective[gid(n) + 1] = True
        self.puddle_ids = np.array([gid(n) for n, _, _ in self.spec.puddles], int)
        self.puddle_xy = np.array([[x, y] for _, x, y in self.spec.puddles]).reshape(-1, 2)
        self.mat_puddle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "puddle")
        self.mat_puddle_refl = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "puddle_refl")

        def mocap(body: str) -> int:
            return int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)])

        self.mocap_rig, self.mocap_sun = mocap("rig"), mocap("sunrig")
        self.mocap_actor = [mocap(a.body) for a in self.spec.actors]
        self.mocap_banner = [mocap(bn.body) for bn in self.spec.banners]
        self.caster_geoms = np.zeros(m.ngeom + 1, bool)
        for a in list(self.spec.actors) + list(self.spec.banners):
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, a.body)
            self.caster_geoms[np.nonzero(m.geom_bodyid == bid)[0] + 1] = True
        self._renderer = None
        self._boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    # ------------------------------------------------------------------ state
    def renderer(self):
        if self._renderer is None:
            from .render import SceneRenderer
            self._renderer = SceneRenderer(self.model, fog=self.spec.fog)
        return self._renderer

    def set_frame(self, i: int) -> np.ndarray:
        """Move every mocap body to its pose at frame i; returns the rig pose."""
        cfg, d, route = self.cfg, self.data, self.plan.route
        t = i / self.plan.fps
        T_rig = rig_matrix(self.plan, i, cfg.camera_height_m)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(T_rig[:3, :3]).ravel())
        d.mocap_pos[self.mocap_rig], d.mocap_quat[self.mocap_rig] = T_rig[:3, 3], q
        d.mocap_pos[self.mocap_sun] = [T_rig[0, 3], T_rig[1, 3], 0.0]
        s_r = float(route.s_at(t))
        boxes = []
        for a, mid in zip(self.spec.actors, self.mocap_actor, strict=True):
            if a.kind == "lead":
                s = s_r + a.s0 + 4.0 * np.sin(0.35 * t)
                yaw_off = 0.0
            elif a.kind == "oncoming":
                s = s_r + ((a.s0 - a.speed * t - s_r + 20.0) % 150.0) - 20.0
                yaw_off = np.pi
            else:
                s = s_r + ((a.s0 + a.speed * t - s_r + 10.0) % 70.0) - 10.0
                yaw_off = 0.0 if a.speed > 0 else np.pi
            xy, yaw = route.point_at(s, a.lateral)
            yaw = float(yaw) + yaw_off
            d.mocap_pos[mid] = [xy[0], xy[1], 0.0]
            d.mocap_quat[mid] = _yaw_quat(yaw)
            boxes.append((np.array([xy[0], xy[1], a.z]), _rz(yaw), np.array(a.half)))
        for bn, mid in zip(self.spec.banners, self.mocap_banner, strict=True):
            lat = (grid_for(self.env).lane_offset
                                       + bn.amp * np.sin(bn.omega * t + bn.phase))
            xy, yaw = route.point_at(bn.s, float(lat))
            d.mocap_pos[mid] = [xy[0], xy[1], bn.height]
            d.mocap_quat[mid] = _yaw_quat(float(yaw))
            boxes.append((np.array([xy[0], xy[1], bn.height]), _rz(float(yaw)), np.array(bn.half)))
        self._boxes = boxes
        # Reflections cost one extra scene pass per reflective geom: only the nearest puddles
        # ahead get the mirror material, the rest keep the look without the reflection.
        if len(self.puddle_ids):
            rel = self.puddle_xy - T_rig[:2, 3]
            fwd = rel @ T_rig[:2, 0]
            side = rel @ T_rig[:2, 1]
            ok = (fwd > 2.0) & (fwd < 40.0) & (np.abs(side) < fwd)
            k = 1 if self.plan.weather == "wet" else 2
            order = np.argsort(np.where(ok, fwd, np.inf))[:k]
            mats = np.full(len(self.puddle_ids), self.mat_puddle)
            mats[order[ok[order]]] = self.mat_puddle_refl
            self.model.geom_matid[self.puddle_ids] = mats
        mujoco.mj_forward(self.model, d)
        return T_rig

    def T_world_cam(self, name: str) -> np.ndarray:
        """Current OpenCV pose of a camera, from MuJoCo's own camera frame."""
        cid = self.cam[name]
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = self.data.cam_xpos[cid]
        return T

    # ------------------------------------------------------------------ rendering
    def render(self, i: int) -> dict[str, np.ndarray]:
        """All streams of frame i: left, right, depth, supervisory, tags (+ gid for tests)."""
        cfg, hc, r = self.cfg, self.cfg.hard_cases, self.renderer()
        T_rig = self.set_frame(i)
        W, H = cfg.width, cfg.height
        left = r.rgb(self.data, self.cam["left"], W, H)
        right = r.rgb(self.data, self.cam["right"], W, H)
        gid, depth_raw = r.seg_depth(self.data, self.cam["left"], W, H)
        depth = ground_truth_depth(depth_raw, r.far)
        sc = cfg.supervisory
        gid_s, dep_s = r.seg_depth(self.data, self.cam["sup"], sc.width, sc.height)
        rng = rng_for(self.seed, self.env, self.index, i, _FRAME)
        sup_raw = supervisory_depth(ground_truth_depth(dep_s, r.far), gid_s, self.albedo,
                                    self.reflective, sc, rng)
        from ipr_exp.data import register_depth

        sup = register_depth(sup_raw, opencv_intrinsics(self.K_sup), self.T_cam_sup,
                             opencv_intrinsics(self.K), out_size=(W, H))

        T_wl = T_rig @ self.T_body_left
        tags = self.lut[gid + 1].copy()
        day = not self.plan.low_light
        if cfg.lens_blur_px > 0:  # the optics' point-spread function (also removes the
            # renderer's aliasing staircases, which no real camera shows)
            left = effects.lens_blur(left, cfg.lens_blur_px)
            right = effects.lens_blur(right, cfg.lens_blur_px)
        if cfg.auto_exposure and day:  # one gain for both cameras, as a synced rig does
            gain = effects.exposure_gain(left, np.ones(gid.shape, bool), cfg.exposure_target,
                                         cfg.max_gain)
            left, right = effects.apply_gain(left, gain), effects.apply_gain(right, gain)
        to_sun = -self.spec.sun_dir
        if hc.own_shadow or hc.moving_shadows:
            own_rear, own_sun, mov = self._shadow_masks(depth, gid, T_rig, T_wl, day, to_sun)
            if hc.own_shadow:
                k = 0.7 if self.plan.low_light else 0.45
                left = _darken(left, own_rear, k)
                fb = self.K[0, 0] * cfg.baseline_m
                right = _darken(right, _warp_to_right(own_rear, depth, fb), k)
                tags[own_rear | own_sun] |= BIT["own_shadow"]
            tags[mov] |= BIT["moving_shadows"]
        if hc.glare:
            bg = gid < 0
            left, gmask = effects.glare(left, self.K, T_wl, bg, depth, to_sun if day else None,
                                        self.spec.lamps if not day else np.zeros((0, 3)))
            T_wr = T_wl.copy()
            T_wr[:3, 3] += T_wl[:3, 0] * cfg.baseline_m
            right, _ = effects.glare(right, self.K, T_wr, bg, depth, to_sun if day else None,
                                     self.spec.lamps if not day else np.zeros((0, 3)))
            tags[gmask] |= BIT["glare"]
        if self.plan.low_light:
            left = effects.low_light_noise(left, rng)
            right = effects.low_light_noise(right, rng)
            # the whole frame is dark (headlights and lamps only), so every pixel carries
            # the tag; its untagged reference is the day sessions' untagged pixels
            tags |= BIT["low_light"]
        return {"left": left, "right": right, "depth": depth, "supervisory": sup,
                "tags": tags, "gid": gid}

    def _shadow_masks(self, depth: np.ndarray, gid: np.ndarray, T_rig: np.ndarray,
                      T_wl: np.ndarray, day: bool, to_sun: np.ndarray, stride: int = 2,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Own shadow from the rear light, own shadow from the sun, moving-caster shadows.

        Exact ray/box tests on every `stride`-th pixel, upsampled (cheap; edges +-1 px)."""
        hc = self.cfg.hard_cases
        shape = depth.shape
        pts, valid = backproject(depth, self.K, T_wl, stride)
        n = len(pts)
        own_rear = np.zeros(n, bool)
        own_sun = np.zeros(n, bool)
        mov = np.zeros(n, bool)
        R, p = T_rig[:3, :3], T_rig[:3, 3]
        if hc.own_shadow and n:
            robot = [(R @ ROBOT_BOX_CENTER + p, R, ROBOT_BOX_HALF)]
            rear_w = R @ REAR_LIGHT_POS + p
            dvec = pts - rear_w
            dist = np.linalg.norm(dvec, axis=1)
            cone = dvec @ (R @ REAR_LIGHT_DIR) > np.cos(np.deg2rad(REAR_LIGHT_CUTOFF_DEG)) * dist
            own_rear = cone & shadow_mask(pts, robot, light_pos=rear_w)
            if day:
                own_sun = shadow_mask(pts, robot, to_light_dir=to_sun)
        if hc.moving_shadows and day and n and self._boxes:
            near = [b for b in self._boxes if np.linalg.norm(b[0][:2] - p[:2]) < 90.0]
            mov = shadow_mask(pts, near, to_light_dir=to_sun)

        def full(m: np.ndarray) -> np.ndarray:
            g = np.zeros(valid.shape, bool)
            g[valid] = m
            return upsample_mask(g, stride, shape) & np.isfinite(depth)

        mov_full = full(mov) & ~self.caster_geoms[gid + 1]
        return full(own_rear), full(own_sun), mov_full

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
