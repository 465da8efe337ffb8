"""Simulator configuration as plain dataclasses.

Only primitives, lists, dicts and nested dataclasses are used so the classes double as
OmegaConf structured configs for the lead's Hydra configs and profiles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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

    width: int = 256
    height: int = 192
    fovy_deg: float = 55.0
    min_range_m: float = 0.5
    max_range_m: float = 30.0
    noise_a_m: float = 0.01  # sigma = a + b z^2
    noise_b_per_m: float = 0.0008
    dropout_random: float = 0.01  # independent per-pixel dropout
    dropout_dark: float = 0.7  # probability of no return on dark surfaces
    dark_albedo: float = 0.12  # mean albedo below which a surface counts as dark
    dropout_reflective: float = 0.85  # probability of no return on reflective surfaces
    dropout_edges: float = 0.5  # flying-pixel removal at depth discontinuities
    # Mount of the sensor in the left camera's OpenCV frame (x right, y down, z forward).
    mount_xyz_m: list[float] = field(default_factory=lambda: [0.12, -0.08, 0.05])
    mount_rpy_deg: list[float] = field(default_factory=lambda: [1.0, -3.0, 2.0])


@dataclass
class ReferenceConfig:
    """Lidar-SLAM stand-in: ground truth plus random-walk drift and per-frame jitter."""

    drift_trans_m_per_sqrt_m: float = 0.01  # translation random walk per metre travelled
    drift_yaw_rad_per_sqrt_m: float = 0.0005
    noise_trans_m: float = 0.02  # per-frame jitter
    noise_rot_rad: float = 0.002


@dataclass
class SimConfig:
    """Everything that determines a generated dataset (together with the seed)."""

    width: int = 320
    height: int = 240
    fovy_deg: float = 60.0
    baseline_m: float = 0.5
    camera_height_m: float = 1.6
    fps: float = 10.0
    frames_per_session: int = 200
    sessions: dict[str, int] = field(default_factory=lambda: {"city": 4, "neighborhood": 2})
    weather: list[str] = field(default_factory=lambda: list(WEATHER_PRESETS))
    fast_turn_every: int = 2  # sessions with i % k == k-1 get fast turns (0 = never)
    low_light_every: int = 2  # sessions with i % k == k-1 are dark, if low_light is on
    hard_cases: HardCasesConfig = field(default_factory=HardCasesConfig)
    supervisory: SupervisoryConfig = field(default_factory=SupervisoryConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    min_speed_mps: float = 3.0  # cruise speeds are drawn in [min, max]; turns are slower
    max_speed_mps: float = 10.0
    # ordinary turns stay under this yaw rate (a car or Jackal-like robot: ~30 deg/s);
    # only fast-turn stress sessions exceed it
    max_yaw_rate_deg_s: float = 28.0
    straight_weight: float = 0.45  # chance of going straight at a junction (rest: turns)
    stop_probability: float = 0.3  # chance of a full stop before a turn
    start_speed_mps: float = 0.0  # speed at frame 0 (0: from rest, then 1.5 m/s^2)
    texel_px_per_m: float = 0.0  # surface texture density; 0: follow the render resolution
    max_texture_px: int = 4096  # cap on the side of one texture (GPU/llvmpipe memory)
    # day sessions: the cameras' auto-exposure lifts dark (shaded) street scenes to a
    # median luminance of exposure_target (gain 1..max_gain); night sessions stay dark
    lens_blur_px: float = 0.7  # sigma of the lens point-spread function (0: none)
    auto_exposure: bool = True
    exposure_target: float = 95.0
    max_gain: float = 1.5
    shadow_size: int = 1024  # shadow-map resolution
    msaa_samples: int = 0  # offscreen multisampling; 0 is much faster on llvmpipe
    workers: int = 2
    shard: int = 0
    num_shards: int = 1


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


#: (key, low, high): the range each numeric simulator setting must lie in (inclusive);
#: checked at start-up so a bad value fails before anything is rendered
_RANGES: tuple[tuple[str, float, float], ...] = (
    ("width", 16, 8192), ("height", 16, 8192), ("fovy_deg", 1.0, 170.0),
    ("baseline_m", 1e-3, 10.0), ("camera_height_m", 0.0, 100.0), ("fps", 0.1, 1000.0),
    ("frames_per_session", 1, 10**7), ("fast_turn_every", 0, 10**6),
    ("low_light_every", 0, 10**6), ("min_speed_mps", 0.0, 100.0),
    ("max_speed_mps", 0.0, 100.0), ("max_yaw_rate_deg_s", 1e-3, 1000.0),
    ("straight_weight", 0.0, 1.0), ("stop_probability", 0.0, 1.0),
    ("start_speed_mps", 0.0, 100.0), ("texel_px_per_m", 0.0, 1e5),
    ("max_texture_px", 16, 65536), ("lens_blur_px", 0.0, 100.0),
    ("exposure_target", 1.0, 255.0), ("max_gain", 1.0, 100.0), ("shadow_size", 16, 16384),
    ("msaa_samples", 0, 64), ("workers", 1, 1024), ("num_shards", 1, 10**6),
    ("shard", 0, 10**6),
    ("supervisory.width", 8, 8192), ("supervisory.height", 8, 8192),
    ("supervisory.fovy_deg", 1.0, 170.0), ("supervisory.min_range_m", 0.0, 1e4),
    ("supervisory.max_range_m", 0.0, 1e4), ("supervisory.noise_a_m", 0.0, 100.0),
    ("supervisory.noise_b_per_m", 0.0, 100.0), ("supervisory.dropout_random", 0.0, 1.0),
    ("supervisory.dropout_dark", 0.0, 1.0), ("supervisory.dark_albedo", 0.0, 1.0),
    ("supervisory.dropout_reflective", 0.0, 1.0), ("supervisory.dropout_edges", 0.0, 1.0),
    ("reference.drift_trans_m_per_sqrt_m", 0.0, 10.0),
    ("reference.drift_yaw_rad_per_sqrt_m", 0.0, 10.0), ("reference.noise_trans_m", 0.0, 10.0),
    ("reference.noise_rot_rad", 0.0, 10.0),
)


def range_errors(cfg: SimConfig) -> list[str]:
    """Every out-of-range simulator setting, as "sim.<key>: ... " messages (empty if fine)."""
    errors = []
    for key, lo, hi in _RANGES:
        value: object = cfg
        for part in key.split("."):
            value = getattr(value, part)
        if not lo <= float(value) <= hi:  # type: ignore[arg-type]
            errors.append(f"sim.{key}: {value} is outside [{lo:g}, {hi:g}]")
    if cfg.max_speed_mps < cfg.min_speed_mps:
        errors.append(f"sim.max_speed_mps: {cfg.max_speed_mps} is below sim.min_speed_mps "
                      f"({cfg.min_speed_mps})")
    if cfg.shard >= cfg.num_shards:
        errors.append(f"sim.shard: {cfg.shard} must be below sim.num_shards ({cfg.num_shards})")
    if cfg.supervisory.max_range_m <= cfg.supervisory.min_range_m:
        errors.append("sim.supervisory.max_range_m: must exceed sim.supervisory.min_range_m")
    errors += [f"sim.sessions.{env}: {n} sessions; give 0 or more"
               for env, n in cfg.sessions.items() if int(n) < 0]
    return errors
