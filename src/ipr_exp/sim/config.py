"""Simulator configuration as plain dataclasses.

Only primitives, lists, dicts and nested dataclasses are used so the classes double as
OmegaConf structured configs for the lead's Hydra configs and profiles. Each numeric
field states its range in its annotation (``contracts/ranges``; OmegaConf keeps the base
type), checked at start-up with the parts' settings (``ipr_exp.config_ranges``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from ipr_exp.contracts.ranges import Fraction, Range

#: a position or an angle per axis (signed, no bound)
Reals = Annotated[list[float], Range()]
#: sessions per environment
SessionCounts = Annotated[dict[str, int], Range(0)]

WEATHER_PRESETS = ("clear", "wet", "snow", "leaves", "fog")
ENVIRONMENTS = ("city", "neighborhood")


@dataclass
class HardCasesConfig:
    """Switches for the perception hard cases; each one is tagged per pixel when enabled."""

    puddles: bool = True  # reflective puddles (and the reflective road in wet weather)
    own_shadow: bool = True  # the robot's own moving shadow
    moving_shadows: bool = True  # shadows of moving occluders (banners, cars, people)
    glare: bool = True  # sun / lamp glare and image-space lens flare
    textureless_walls: bool = True
    repetitive_textures: bool = True  # periodic louvred facades and zebra crossings
    dynamic_objects: bool = True  # moving cars and pedestrians
    low_light: bool = True  # dark, headlight-only sessions (every `low_light_every`-th)


HARD_CASE_NAMES = (
    "puddles",
    "own_shadow",
    "moving_shadows",
    "glare",
    "textureless_walls",
    "repetitive_textures",
    "dynamic_objects",
    "low_light",
)


@dataclass
class SupervisoryConfig:
    """A Kinect/lidar-like depth sensor used as the across-sensor supervision signal."""

    width: Annotated[int, Range(8, 8192)] = 256
    height: Annotated[int, Range(8, 8192)] = 192
    fovy_deg: Annotated[float, Range(1.0, 170.0)] = 55.0
    min_range_m: Annotated[float, Range(0.0, 1e4)] = 0.5
    max_range_m: Annotated[float, Range(0.0, 1e4)] = 30.0
    noise_a_m: Annotated[float, Range(0.0, 100.0)] = 0.01  # sigma = a + b z^2
    noise_b_per_m: Annotated[float, Range(0.0, 100.0)] = 0.0008
    dropout_random: Fraction = 0.01  # independent per-pixel dropout
    dropout_dark: Fraction = 0.7  # probability of no return on dark surfaces
    dark_albedo: Fraction = 0.12  # mean albedo below which a surface counts as dark
    dropout_reflective: Fraction = 0.85  # probability of no return on reflective surfaces
    dropout_edges: Fraction = 0.5  # flying-pixel removal at depth discontinuities
    # Mount of the sensor in the left camera's OpenCV frame (x right, y down, z forward).
    mount_xyz_m: Reals = field(default_factory=lambda: [0.12, -0.08, 0.05])
    mount_rpy_deg: Reals = field(default_factory=lambda: [1.0, -3.0, 2.0])


@dataclass
class ReferenceConfig:
    """Lidar-SLAM stand-in: ground truth plus random-walk drift and per-frame jitter."""

    # translation random walk per metre travelled
    drift_trans_m_per_sqrt_m: Annotated[float, Range(0.0, 10.0)] = 0.01
    drift_yaw_rad_per_sqrt_m: Annotated[float, Range(0.0, 10.0)] = 0.0005
    noise_trans_m: Annotated[float, Range(0.0, 10.0)] = 0.02  # per-frame jitter
    noise_rot_rad: Annotated[float, Range(0.0, 10.0)] = 0.002


@dataclass
class SimConfig:
    """Everything that determines a generated dataset (together with the seed)."""

    width: Annotated[int, Range(16, 8192)] = 320
    height: Annotated[int, Range(16, 8192)] = 240
    fovy_deg: Annotated[float, Range(1.0, 170.0)] = 60.0
    baseline_m: Annotated[float, Range(1e-3, 10.0)] = 0.5
    camera_height_m: Annotated[float, Range(0.0, 100.0)] = 1.6
    fps: Annotated[float, Range(0.1, 1000.0)] = 10.0
    frames_per_session: Annotated[int, Range(1, 10**7)] = 200
    sessions: SessionCounts = field(default_factory=lambda: {"city": 4, "neighborhood": 2})
    weather: list[str] = field(default_factory=lambda: list(WEATHER_PRESETS))
    # sessions with i % k == k-1 get fast turns (0 = never)
    fast_turn_every: Annotated[int, Range(0, 10**6)] = 2
    # sessions with i % k == k-1 are dark, if low_light is on
    low_light_every: Annotated[int, Range(0, 10**6)] = 2
    hard_cases: HardCasesConfig = field(default_factory=HardCasesConfig)
    supervisory: SupervisoryConfig = field(default_factory=SupervisoryConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    # cruise speeds are drawn in [min, max]; turns are slower
    min_speed_mps: Annotated[float, Range(0.0, 100.0, at_most="max_speed_mps")] = 3.0
    max_speed_mps: Annotated[float, Range(0.0, 100.0)] = 10.0
    # ordinary turns stay under this yaw rate (a car or Jackal-like robot: ~30 deg/s);
    # only fast-turn stress sessions exceed it
    max_yaw_rate_deg_s: Annotated[float, Range(1e-3, 1000.0)] = 28.0
    straight_weight: Fraction = 0.45  # chance of going straight at a junction (rest: turns)
    stop_probability: Fraction = 0.3  # chance of a full stop before a turn
    # speed at frame 0 (0: from rest, then 1.5 m/s^2)
    start_speed_mps: Annotated[float, Range(0.0, 100.0)] = 0.0
    # surface texture density; 0: follow the render resolution
    texel_px_per_m: Annotated[float, Range(0.0, 1e5)] = 0.0
    # cap on the side of one texture (GPU/llvmpipe memory)
    max_texture_px: Annotated[int, Range(16, 65536)] = 4096
    # sigma of the lens point-spread function (0: none)
    lens_blur_px: Annotated[float, Range(0.0, 100.0)] = 0.7
    # day sessions: the cameras' auto-exposure lifts dark (shaded) street scenes to a
    # median luminance of exposure_target (gain 1..max_gain); night sessions stay dark
    auto_exposure: bool = True
    exposure_target: Annotated[float, Range(1.0, 255.0)] = 95.0
    max_gain: Annotated[float, Range(1.0, 100.0)] = 1.5
    shadow_size: Annotated[int, Range(16, 16384)] = 1024  # shadow-map resolution
    # offscreen multisampling; 0 is much faster on llvmpipe
    msaa_samples: Annotated[int, Range(0, 64)] = 0
    workers: Annotated[int, Range(1, 1024)] = 2
    shard: Annotated[int, Range(0, 10**6)] = 0
    num_shards: Annotated[int, Range(1, 10**6)] = 1


def is_fast_turn_session(cfg: SimConfig, index: int) -> bool:
    """Whether session `index` of an environment contains fast (track-losing) turns."""
    k = cfg.fast_turn_every
    return k > 0 and index % k == k - 1


def is_low_light_session(cfg: SimConfig, index: int) -> bool:
    """Whether session `index` of an environment is a dark, headlight-only session."""
    k = cfg.low_light_every
    return bool(cfg.hard_cases.low_light) and k > 0 and index % k == k - 1


def session_weather(cfg: SimConfig, index: int) -> str:
    """Weather preset of session `index`: the configured list, cycled per environment."""
    if not cfg.weather:
        return "clear"
    w = cfg.weather[index % len(cfg.weather)]
    if w not in WEATHER_PRESETS:
        raise ValueError(f"unknown weather preset {w!r}; expected one of {WEATHER_PRESETS}")
    return w


def enabled_hard_cases(cfg: SimConfig) -> list[str]:
    """Names of the enabled hard cases, in tag-bit order."""
    return [n for n in HARD_CASE_NAMES if getattr(cfg.hard_cases, n)]


def range_errors(cfg: SimConfig) -> list[str]:
    """The checks a range cannot state (each field's own range is in its annotation and
    checked by ``ipr_exp.config_ranges`` with the parts' settings)."""
    errors = []
    if cfg.shard >= cfg.num_shards:
        errors.append(f"sim.shard: {cfg.shard} must be below sim.num_shards ({cfg.num_shards})")
    if cfg.supervisory.max_range_m <= cfg.supervisory.min_range_m:
        errors.append("sim.supervisory.max_range_m: must exceed sim.supervisory.min_range_m")
    return errors
