"""Car-like motion, surface detail that follows the render resolution, and the KITTI-like
session preset (no rendering: these are properties of plans and textures)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import compose_cfg
from omegaconf import OmegaConf

from ipr_exp.data.summary import trajectory_stats
from ipr_exp.sim import textures as tx
from ipr_exp.sim.config import SimConfig, is_fast_turn_session
from ipr_exp.sim.materials import texel_density
from ipr_exp.sim.session import plan_session, world_left_poses

# the camera's small pitch/roll vibration adds up to ~2 deg/s to the measured rate
VIBRATION_DEG_S = 3.0


def _stats(cfg: SimConfig, env: str, index: int, seed: int = 0) -> dict[str, float]:
    plan = plan_session(cfg, env, index, seed)
    return trajectory_stats(world_left_poses(cfg, plan), plan.times())


def _yaw_rates(cfg: SimConfig, env: str, index: int) -> np.ndarray:
    plan = plan_session(cfg, env, index, 0)
    yaw = np.array([plan.route.rig_pose(t, 1.6)[1] for t in plan.times()])
    heading = np.unwrap(np.arctan2(yaw[:, 1, 0], yaw[:, 0, 0]))
    return np.degrees(np.diff(heading)) * cfg.fps


@pytest.mark.parametrize("env", ["city", "neighborhood"])
def test_ordinary_sessions_turn_like_a_car(env: str):
    cfg = SimConfig(frames_per_session=400)
    for index in range(4):
        if is_fast_turn_session(cfg, index):
            continue
        s = _stats(cfg, env, index)
        assert s["max_turn_deg_s"] <= cfg.max_yaw_rate_deg_s + VIBRATION_DEG_S, (index, s)
        assert s["max_speed_mps"] <= cfg.max_speed_mps + 0.1
        assert s["mean_speed_mps"] >= 2.0
        # smooth: the yaw rate ramps in and out of a turn (no step from 0 to the turn rate)
        rate = _yaw_rates(cfg, env, index)
        assert np.abs(rate).max() > 10.0, "the route should contain turns"
        assert np.abs(np.diff(rate)).max() <= 6.0


def test_fast_turn_sessions_are_the_only_fast_ones():
    cfg = SimConfig(frames_per_session=400)
    fast = [i for i in range(4) if is_fast_turn_session(cfg, i)]
    assert fast
    assert max(_stats(cfg, "city", i)["max_turn_deg_s"] for i in fast) > 60.0


def test_kitti_like_preset_drives_like_a_kitti_sequence():
    cfg = compose_cfg(["sim=kitti_like", "profile=default"])
    assert (cfg.sim.width, cfg.sim.height, cfg.sim.baseline_m) == (1226, 370, 0.54)
    sim = OmegaConf.to_object(cfg.sim)
    sim.frames_per_session = 300
    fy = cfg.sim.height / 2 / np.tan(np.radians(cfg.sim.fovy_deg) / 2)
    assert fy == pytest.approx(718, rel=0.03)  # KITTI's focal length
    for index in range(2):
        s = _stats(sim, "city", index)
        assert s["max_turn_deg_s"] <= 20.0 + VIBRATION_DEG_S
        assert 6.0 <= s["mean_speed_mps"] <= 12.0
        assert s["max_speed_mps"] >= 8.0


def test_texture_density_follows_render_resolution():
    lo, hi = SimConfig(width=320, height=240), SimConfig(width=640, height=480)
    assert texel_density(hi) == pytest.approx(2 * texel_density(lo))
    # one texel covers at most one image pixel at 4 m
    footprint = 4.0 * 2 * np.tan(np.radians(60.0) / 2) / 240
    assert 1.0 / texel_density(lo) == pytest.approx(footprint)
    assert tx.texture_px(56.0, texel_density(lo)) > 2 * tx.texture_px(56.0, 20.0)
    assert tx.texture_px(500.0, 1000.0) == 4096  # capped


def test_asphalt_has_fine_untiled_detail():
    rng = np.random.default_rng(0)
    img = tx.asphalt(rng, 512, 50.0, 0.3)[..., 0].astype(np.float32)
    # fine detail: neighbouring texels differ (a blurred 256 px texture would not)
    assert np.abs(np.diff(img, axis=1)).mean() > 4.0
    # never tiled: two halves are uncorrelated
    a, b = img[:, :256].ravel(), img[:, 256:].ravel()
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.2


def test_louvres_repeat_exactly_and_plain_walls_stay_flat():
    rng = np.random.default_rng(1)
    img = tx.louvres(rng, (0.7, 0.7, 0.7), 50.0, period_m=0.6)
    p = 30  # 0.6 m at 50 texels per metre
    assert np.array_equal(img[:, :p], img[:, p:2 * p])
    assert img[:, :p].std() > 10
    flat = tx.plain((0.7, 0.7, 0.7), rng).astype(np.float32)
    assert flat.std() < 3


def test_auto_exposure_lifts_dark_frames_only_within_limits():
    from ipr_exp.sim import effects

    dark = np.full((10, 10, 3), 40, np.uint8)
    mask = np.ones((10, 10), bool)
    g = effects.exposure_gain(dark, mask, target=95.0, max_gain=1.5)
    assert g == pytest.approx(1.5)  # capped
    assert effects.exposure_gain(dark, mask, 60.0, 3.0) == pytest.approx(1.5)
    bright = np.full((10, 10, 3), 200, np.uint8)
    assert effects.exposure_gain(bright, mask, 95.0, 1.5) == 1.0  # never darkens
    out = effects.apply_gain(np.array([[[100, 200, 250]]], np.uint8), 1.5)
    assert out.tolist() == [[[150, 255, 255]]]  # saturates like a sensor
