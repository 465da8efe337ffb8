import numpy as np

from ipr_exp.data import register_depth
from ipr_exp.data.registration import backproject_depth, project_points

K_CAM = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
K_SUP = np.array([[500.0, 0, 160], [0, 500.0, 120], [0, 0, 1]])


def _rot_y(a: float) -> np.ndarray:
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _rays(K: np.ndarray, w: int, h: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T


def test_planar_scene_matches_analytic_depth() -> None:
    T = np.eye(4)
    T[:3, :3] = _rot_y(np.deg2rad(2.0))
    T[:3, 3] = [0.2, -0.1, 0.05]
    n = np.array([0.1, -0.05, 1.0])
    n /= np.linalg.norm(n)
    d = 5.0  # plane n . X = d in the camera frame
    # The same plane in the supervisory frame: (R^T n) . X_s = d - n . t
    n_s, d_s = T[:3, :3].T @ n, d - n @ T[:3, 3]
    depth_sup = (d_s / (_rays(K_SUP, 320, 240) @ n_s)).astype(np.float32)
    depth_sup[100:140, 150:170] = np.nan  # a hole in the supervisory data

    reg = register_depth(depth_sup, K_SUP, T, K_CAM, (160, 120))
    truth = d / (_rays(K_CAM, 160, 120) @ n)

    assert reg.shape == (120, 160) and reg.dtype == np.float32
    covered = np.isfinite(reg)
    assert covered.mean() > 0.9
    err = np.abs(reg[covered] - truth[covered])
    assert np.median(err) < 1e-3
    assert err.max() < 3e-3  # within about one pixel of depth gradient (~1.7 mm/px)

    # The hole stays NaN: pixels whose ray hits the plane inside the hole get no depth.
    pts = (truth[..., None] * _rays(K_CAM, 160, 120)).reshape(-1, 3)
    uv, _ = project_points(K_SUP, np.linalg.inv(T), pts)
    uv = uv.reshape(120, 160, 2)
    inside_hole = (uv[..., 0] > 152) & (uv[..., 0] < 167) & (uv[..., 1] > 102) & (uv[..., 1] < 137)
    assert inside_hole.sum() > 20
    assert np.isnan(reg[inside_hole]).all()


def test_identity_returns_input_exactly() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 30.0, size=(24, 32)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = np.nan
    out = register_depth(depth, K_CAM, np.eye(4), K_CAM, (32, 24))
    np.testing.assert_array_equal(out, depth)


def test_zbuffer_keeps_nearest_point() -> None:
    """Brute-force reference: every target pixel holds the minimum depth landing on it."""
    rng = np.random.default_rng(1)
    K_s = np.array([[20.0, 0, 10], [0, 20.0, 7], [0, 0, 1]])
    K_c = np.array([[12.0, 0, 6], [0, 12.0, 5], [0, 0, 1]])
    depth = rng.uniform(0.3, 4.0, size=(15, 20))
    T = np.eye(4)
    T[:3, :3] = _rot_y(0.1)
    T[:3, 3] = [0.3, 0.05, -0.1]
    out = register_depth(depth, K_s, T, K_c, (12, 10))

    ref = np.full((10, 12), np.inf)
    pts, _ = backproject_depth(depth, K_s)
    uv, z = project_points(K_c, T, pts)
    for (u, v), zz in zip(uv, z, strict=True):
        iu, iv = int(np.floor(u + 0.5)), int(np.floor(v + 0.5))
        if zz > 0 and 0 <= iu < 12 and 0 <= iv < 10:
            ref[iv, iu] = min(ref[iv, iu], zz)
    ref[np.isinf(ref)] = np.nan
    assert np.isfinite(ref).sum() > 50
    np.testing.assert_allclose(out, ref.astype(np.float32), rtol=1e-6)


def test_points_behind_or_outside_are_dropped() -> None:
    depth = np.full((12, 16), 2.0)
    behind = np.eye(4)
    behind[:3, :3] = _rot_y(np.pi)
    assert np.isnan(register_depth(depth, K_CAM, behind, K_CAM, (16, 12))).all()
    far_left = np.eye(4)
    far_left[0, 3] = 100.0
    assert np.isnan(register_depth(depth, K_CAM, far_left, K_CAM, (16, 12))).all()
    assert np.isnan(register_depth(np.full((4, 4), np.nan), K_CAM, np.eye(4), K_CAM,
                                   (4, 4))).all()
