"""The sensor rig: stereo pair, supervisory depth sensor and the robot body, as one mocap body.

Rig body frame: x forward, y left, z up, origin midway between the two cameras at camera
height. Cameras are described to MuJoCo in its convention (x right, y up, looking along -z);
poses we export use OpenCV axes (x right, y down, z forward): R_cv = R_mj @ diag(1, -1, -1).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from .config import SimConfig

# Columns: OpenCV camera axes expressed in the rig body frame.
R_BODY_CV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CV_TO_MJ = np.diag([1.0, -1.0, -1.0])

# Robot body box (rig frame): behind the cameras, so it is never in view but casts a shadow.
ROBOT_BOX_CENTER = np.array([-1.3, 0.0, -0.65])
ROBOT_BOX_HALF = np.array([1.2, 0.75, 0.5])
# A low light far behind (like a low sun or a following vehicle): the body shadow is a wedge
# down the lane ahead, ending ~20-30 m out.
REAR_LIGHT_POS = np.array([-10.0, 0.0, 0.3])
REAR_LIGHT_DIR = np.array([1.0, 0.0, -0.06]) / np.linalg.norm([1.0, 0.0, -0.06])
REAR_LIGHT_CUTOFF_DEG = 30.0


def intrinsics(width: int, height: int, fovy_deg: float) -> np.ndarray:
    """Pinhole K of a MuJoCo camera: fy = (H/2)/tan(fovy/2), fx = fy, principal point centred."""
    fy = (height / 2.0) / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[fy, 0.0, width / 2.0], [0.0, fy, height / 2.0], [0.0, 0.0, 1.0]])


def opencv_intrinsics(K: np.ndarray) -> np.ndarray:
    """K in the convention of OpenCV and ``ipr_exp.data``: pixel centres at integers.

    MuJoCo's image plane puts pixel (u, v)'s centre at (u + 0.5, v + 0.5) for a principal
    point at (W/2, H/2); everything written to disk, and every call into ``ipr_exp.data``
    (registration), uses the integer-centre convention instead.
    """
    out = np.array(K, dtype=float, copy=True)
    out[0, 2] -= 0.5
    out[1, 2] -= 0.5
    return out


def rpy_matrix(rpy_deg: list[float]) -> np.ndarray:
    """Rotation from roll/pitch/yaw (degrees) about the camera's z, x and y axes (OpenCV)."""
    r, p, y = np.deg2rad(rpy_deg)
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    return ry @ rx @ rz


def T_cam_sup(cfg: SimConfig) -> np.ndarray:
    """4x4 transform taking supervisory-sensor (OpenCV) points into the left camera frame."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(list(cfg.supervisory.mount_rpy_deg))
    T[:3, 3] = np.asarray(cfg.supervisory.mount_xyz_m, float)
    return T


def T_body_left(cfg: SimConfig) -> np.ndarray:
    """Left camera (OpenCV) pose in the rig body frame."""
    T = np.eye(4)
    T[:3, :3] = R_BODY_CV
    T[:3, 3] = [0.0, cfg.baseline_m / 2.0, 0.0]
    return T


def _quat(R: np.ndarray) -> str:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return " ".join(f"{v:.9f}" for v in q)


def _cam(name: str, T_body_cv: np.ndarray, fovy: float) -> str:
    p = T_body_cv[:3, 3]
    return (f'<camera name="{name}" pos="{p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" '
            f'quat="{_quat(T_body_cv[:3, :3] @ CV_TO_MJ)}" fovy="{fovy}"/>')


def rig_xml(cfg: SimConfig, own_shadow: bool, low_light: bool, builder: Any) -> str:
    """MJCF of the rig mocap body with cameras 'left', 'right', 'sup', lights and body."""
    tl = T_body_left(cfg)
    tr = tl.copy()
    tr[:3, 3] = [0.0, -cfg.baseline_m / 2.0, 0.0]
    ts = tl @ T_cam_sup(cfg)
    parts = [_cam("left", tl, cfg.fovy_deg), _cam("right", tr, cfg.fovy_deg),
             _cam("sup", ts, cfg.supervisory.fovy_deg)]
    if own_shadow:
        # The rear light casts no GL shadow (a second shadow pass doubles the render cost);
        # the body's shadow from it is applied in image space from an exact ray test.
        geoms: list[str] = []
        builder.geom("robot", "box", ROBOT_BOX_CENTER, ROBOT_BOX_HALF, rgba=(0.8, 0.6, 0.1, 1),
                     target=geoms)
        parts += geoms
        d = REAR_LIGHT_DIR
        p = REAR_LIGHT_POS
        dif = "0.9 0.85 0.75" if low_light else "0.55 0.53 0.5"
        parts.append(f'<light name="rear" pos="{p[0]} {p[1]} {p[2]}" dir="{d[0]:.4f} {d[1]:.4f} '
                     f'{d[2]:.4f}" cutoff="{REAR_LIGHT_CUTOFF_DEG}" exponent="2" '
                     'castshadow="false" '
                     f'diffuse="{dif}" specular="0.1 0.1 0.1"/>')
    if low_light:
        for y in (0.6, -0.6):
            parts.append(f'<light name="head{"l" if y > 0 else "r"}" pos="0.5 {y} -0.9" '
                         f'dir="1 0 -0.1" cutoff="35" exponent="8" castshadow="false" '
                         f'diffuse="1.0 0.95 0.85" specular="0.3 0.3 0.3" '
                         f'attenuation="1 0.02 0.001"/>')
    return f'<body name="rig" mocap="true">{"".join(parts)}</body>'
