"""Hard-case tags, environment differences and the supervisory sensor."""

from __future__ import annotations

import cv2
import numpy as np

from ipr_exp.sim.config import HARD_CASE_NAMES
from ipr_exp.sim.session import SessionSim
from ipr_exp.sim.tags import BIT

from .conftest import no_hard_cases, tiny_config


def _bits(sim: SessionSim, frames) -> int:
    acc = 0
    for i in frames:
        t = sim.render(i)["tags"]
        acc |= int(np.bitwise_or.reduce(t.ravel()))
    return acc


def test_enabled_hard_cases_appear():
    cfg = tiny_config(width=128, height=96, frames_per_session=8, weather=["wet", "clear"])
    day = SessionSim(cfg, "city", 0, seed=1)
    night = SessionSim(cfg, "neighborhood", 1, seed=1)
    try:
        assert not day.plan.low_light and night.plan.low_light
        got_day = _bits(day, range(0, 8, 2))
        got_night = _bits(night, range(0, 8, 3))
    finally:
        day.close()
        night.close()
    for name in HARD_CASE_NAMES:
        if name == "low_light":
            assert got_night & BIT[name], name
            assert not got_day & BIT[name]
        else:
            assert got_day & BIT[name], f"{name} never tagged"


def test_disabled_hard_cases_never_appear():
    cfg = tiny_config(hard_cases=no_hard_cases(), weather=["wet"])
    cfg.low_light_every = 1
    sim = SessionSim(cfg, "city", 0, seed=1)
    try:
        assert _bits(sim, range(0, 6, 2)) == 0
    finally:
        sim.close()
    # one case on: only its bit shows up
    hc = no_hard_cases()
    hc.dynamic_objects = True
    sim = SessionSim(tiny_config(hard_cases=hc), "city", 0, seed=1)
    try:
        assert _bits(sim, [0, 3]) == BIT["dynamic_objects"]
    finally:
        sim.close()


def test_environments_look_different():
    hc = no_hard_cases()
    hc.repetitive_textures = True
    cfg = tiny_config(hard_cases=hc, weather=["clear"], sessions={"city": 3, "neighborhood": 3})

    def stats(env: str, idx: int) -> np.ndarray:
        sim = SessionSim(cfg, env, idx, seed=5)
        try:
            imgs = [sim.render(i)["left"] for i in (0, 5)]
        finally:
            sim.close()
        # hue x saturation: the palette, not the exposure (auto-exposure and the sun's
        # position change brightness from session to session, as in the world)
        hsv = np.concatenate([cv2.cvtColor(im, cv2.COLOR_RGB2HSV).reshape(-1, 3)
                              for im in imgs]).astype(np.float32)
        hist, _ = np.histogramdd(np.stack([hsv[:, 0] // 15, hsv[:, 1] // 32], 1),
                                 bins=(12, 8), range=((0, 12), (0, 8)))
        return hist.ravel() / hist.sum()

    c0, c2 = stats("city", 0), stats("city", 2)
    n0, n2 = stats("neighborhood", 0), stats("neighborhood", 2)

    def dist(a: np.ndarray, b: np.ndarray) -> float:  # total-variation distance
        return 0.5 * float(np.abs(a - b).sum())

    within = max(dist(c0, c2), dist(n0, n2))
    between = min(dist(c0, n0), dist(c2, n2), dist(c0, n2), dist(c2, n0))
    assert between > 1.5 * within, (between, within)
    assert between > 0.2


def test_supervisory_sensor_noise_range_dropout():
    from ipr_exp.sim.sensors import ground_truth_depth, supervisory_depth

    hc = no_hard_cases()
    hc.puddles = True
    cfg = tiny_config(hard_cases=hc, weather=["wet"])
    sc = cfg.supervisory
    sc.width, sc.height = 160, 120
    sim = SessionSim(cfg, "city", 0, seed=2)
    try:
        sim.set_frame(0)
        gid, dep = sim.renderer().seg_depth(sim.data, sim.cam["sup"], sc.width, sc.height)
        gt = ground_truth_depth(dep, sim.renderer().far)
        noisy = [supervisory_depth(gt, gid, sim.albedo, sim.reflective, sc,
                                   np.random.default_rng(k)) for k in range(8)]
        out = sim.render(0)
    finally:
        sim.close()
    stack = np.stack(noisy)
    ok = np.isfinite(stack)
    assert np.nanmax(stack) <= sc.max_range_m
    assert np.nanmin(stack) >= sc.min_range_m
    in_range = np.isfinite(gt) & (gt > sc.min_range_m + 0.5) & (gt < sc.max_range_m - 3)
    drop_frac = 1.0 - ok[:, in_range].mean()
    assert drop_frac > 0.01
    refl = sim.reflective[gid + 1] & in_range
    if refl.any():  # wet road: reflective surfaces mostly return nothing
        assert 1.0 - ok[:, refl].mean() > 0.5
    err = stack - gt[None]
    sigma = sc.noise_a_m + sc.noise_b_per_m * gt**2
    z = np.broadcast_to(gt, stack.shape)
    valid = ok & np.isfinite(z)
    assert np.mean(np.abs(err[valid]) < 4 * np.broadcast_to(sigma, stack.shape)[valid]) > 0.99
    near = valid & (z < 8)
    far = valid & (z > 15)
    assert near.sum() > 50 and far.sum() > 50
    assert np.std(err[far]) > 3 * np.std(err[near])
    # registered into the left camera it agrees with the left ground truth
    reg, gt_l = out["supervisory"], out["depth"]
    both = np.isfinite(reg) & np.isfinite(gt_l) & (gt_l < 10)
    assert both.sum() > 100
    assert np.median(np.abs(reg[both] - gt_l[both])) < 0.1
    assert np.nanmax(reg) <= sc.max_range_m + 1.0
