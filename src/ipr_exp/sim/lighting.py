"""Sun, sky, headlight and fog of one session.

With the glare hard case on, a low sun stands down the first street (drawn from the session
stream, so it varies per session); without it, a high sun from the map stream, the same for
every session of the town. Night sessions keep the sun only as a dim moonlight without
shadows: the rig's headlights and the street lamps light the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mjcf import vec


@dataclass(frozen=True)
class Lighting:
    """MJCF fragments and settings of the session's light and atmosphere."""

    sun_dir: np.ndarray  # direction the sunlight travels (world frame)
    sun_light: str  # the <light> of the sun (inside the sunrig mocap body)
    headlight: str  # MuJoCo's camera headlight: the ambient fill
    sky: tuple[str, str]  # skybox gradient colours
    fog: bool
    fog_rgba: str
    fogstart: float
    fogend: float


def sun_direction(glare: bool, yaw0: float, rm: np.random.Generator,
                  rs: np.random.Generator) -> np.ndarray:
    """Unit vector towards the sun."""
    if glare:  # low sun down the first street: glare
        sun_az = yaw0 + float(rs.uniform(-0.08, 0.08))
        sun_el = float(rs.uniform(0.40, 0.50))
    else:  # no glare wanted: a high sun, the same for every session of the town
        sun_az = float(rm.uniform(0, 2 * np.pi))
        sun_el = float(rm.uniform(1.15, 1.35))
    return np.array([np.cos(sun_el) * np.cos(sun_az), np.cos(sun_el) * np.sin(sun_az),
                     np.sin(sun_el)])


def lighting(env: str, weather: str, low_light: bool, to_sun: np.ndarray) -> Lighting:
    """Light and sky for the session's time of day and weather; fog also in snow."""
    sun_dir = -to_sun
    sun_pos = to_sun * 60.0
    if low_light:
        sun_light = _sun_light(False, sun_pos, sun_dir, diffuse="0.06 0.06 0.09",
                               specular="0 0 0", ambient="0.02 0.02 0.03")
        sky = ("0.02 0.02 0.05", "0.05 0.06 0.10")
        head = '<headlight ambient="0.02 0.02 0.02" diffuse="0.05 0.05 0.05" specular="0 0 0"/>'
    else:
        sun_light = _sun_light(True, sun_pos, sun_dir, diffuse="0.75 0.72 0.66",
                               specular="0.3 0.3 0.3", ambient="0.45 0.45 0.48")
        sky = (("0.55 0.57 0.60", "0.80 0.80 0.82") if weather in ("wet", "fog", "snow") else
               (("0.35 0.55 0.85", "0.85 0.90 0.95") if env == "city" else
                ("0.45 0.62 0.90", "0.95 0.90 0.80")))
        head = ('<headlight ambient="0.15 0.15 0.15" diffuse="0.2 0.2 0.2" '
                'specular="0.05 0.05 0.05"/>')
    fog_rgba = "0.75 0.76 0.78 1" if not low_light else "0.05 0.05 0.07 1"
    fogstart, fogend = (0.05, 0.6) if weather == "fog" else (0.3, 2.5)
    return Lighting(sun_dir=sun_dir, sun_light=sun_light, headlight=head, sky=sky,
                    fog=weather in ("fog", "snow"), fog_rgba=fog_rgba, fogstart=fogstart,
                    fogend=fogend)


def _sun_light(castshadow: bool, pos: np.ndarray, direction: np.ndarray, *, diffuse: str,
               specular: str, ambient: str) -> str:
    """The sun as a directional light; only the day sun casts the one GL shadow pass."""
    return (f'<light name="sun" directional="true" castshadow="{str(castshadow).lower()}" '
            f'pos="{vec(pos)}" dir="{vec(direction)}" diffuse="{diffuse}" '
            f'specular="{specular}" ambient="{ambient}"/>')
