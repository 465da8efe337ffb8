"""Every setting of the stereo SLAM, and how the pixel-valued ones follow the image width."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Annotated

from ipr_exp.contracts.ranges import Count, Fraction, Positive, Range, Size
from ipr_exp.perception.vslam import backend
from ipr_exp.perception.vslam.frontend import FrontendConfig

#: settings measured in pixels, given at ``reference_width`` and scaled with the image width
PIXEL_SETTINGS = ("patch_size", "cell_px", "max_disparity_px", "subpixel_window",
                  "subpixel_search", "search_radius_px", "local_search_radius_px",
                  "pnp_window_px", "pnp_reprojection_px")


#: counts that follow the image width too (ORB-SLAM2: 1000 features at 640 px, 1200 at 752
#: (EuRoC), 2000 at 1241 (KITTI): roughly proportional to the width)
COUNT_SETTINGS = ("n_features", "max_new_points", "max_local_points", "min_init_points")


#: floors below which a scaled setting stops working (an ORB descriptor needs an 11 px
#: patch; SAD refinement a 7x7 window and +-3 px)
SETTING_FLOORS = {"patch_size": 11, "subpixel_window": 3, "subpixel_search": 3,
                  "cell_px": 8, "local_search_radius_px": 2.0}


#: how an edge's cost is read (``SlamSettings.cost_memory``)
COST_MEMORIES = ("frame", "point_mean")


@dataclass
class SlamSettings(FrontendConfig):
    """Every setting of the stereo SLAM (``conf/perception/orb_vslam.yaml``).

    Extraction and stereo-matching settings are inherited from :class:`FrontendConfig`,
    so the two cannot drift apart. Pixel-valued settings and feature counts are given for
    an image ``reference_width`` wide; :meth:`for_width` scales them to the dataset's
    images, so KITTI (1226 px) and a 320 px simulation each get settings made for their size.
    """

    reference_width: Count = 640
    search_radius_px: Positive = 15.0
    local_search_radius_px: Positive = 5.0
    min_init_points: Size = 100
    min_matches: Size = 10
    min_tracked: Size = 30
    pnp_window_px: Positive = 160.0
    pnp_reprojection_px: Positive = 4.0
    pnp_ratio: Fraction = 0.8
    pnp_iterations: Count = 100
    recheck_ratio: Fraction = 0.5
    ba_rounds: Count = 4
    ba_iterations: Count = 10
    robust_rounds: Size = 3
    #: how each motion-only BA round is solved (backend.MOTION_ONLY_SOLVERS): the same error
    #: minimised, "gtsam" ~10x slower (map points pinned as variables)
    motion_only_solver: str = "vectorised"
    #: also scale each edge's information by (1 - c)^2 (floored at INFO_FLOOR), in motion-only
    #: and local BA; outlier gates keep the unscaled sigma. Off: REFERENCE.md s3's consumer
    #: (the Huber threshold alone). A measured alternative (docs/IVSLAM.md)
    cost_information: bool = False
    #: which cost an edge reads (COST_MEMORIES): "frame" (REFERENCE.md s3), the current
    #: frame's cost map at the feature; "point_mean", the running mean of the cost map's
    #: costs at every observation of the edge's map point so far, this frame's included:
    #: an edge's error is mostly its map point's (docs/IVSLAM.md, "Where the headroom lives")
    cost_memory: str = "frame"
    theta_max: Positive = backend.THETA_MAX_STEREO
    local_ba_keyframes: Size = 5
    local_ba_iterations: Annotated[list[int], Range(1)] = field(default_factory=lambda: [5, 10])
    kf_max_frames: Size = 10
    kf_ref_ratio: Fraction = 0.75
    kf_close_tracked_frac: Fraction = 0.05
    kf_close_new_frac: Fraction = 0.035
    kf_min_tracked: Size = 15
    close_depth_baselines: Positive = 35.0
    max_new_points: Size = 300
    failure_keyframes: Size = 3
    max_local_points: Size = 2000
    #: floor on the width-scaled feature count (0 = none): ORB-SLAM2's configurations never
    #: go below 1000 features, and at 320 px half of that loses accuracy (docs/IVSLAM.md)
    min_features: Size = 0

    def __post_init__(self) -> None:
        if self.cost_memory not in COST_MEMORIES:
            raise ValueError(f"perception.cost_memory: '{self.cost_memory}' is not one of "
                             f"{', '.join(COST_MEMORIES)}")
        if self.motion_only_solver not in backend.MOTION_ONLY_SOLVERS:
            raise ValueError(f"perception.motion_only_solver: '{self.motion_only_solver}' is "
                             f"not one of {', '.join(backend.MOTION_ONLY_SOLVERS)}")

    def frontend(self) -> FrontendConfig:
        return FrontendConfig(**{f.name: getattr(self, f.name) for f in fields(FrontendConfig)})

    def for_width(self, width: int) -> SlamSettings:
        """A copy with pixel settings and counts scaled from ``reference_width`` to ``width``."""
        k = float(width) / float(self.reference_width)
        if abs(k - 1.0) < 1e-9 and self.n_features >= self.min_features:
            return self
        out = replace(self, reference_width=int(width))
        floors = {**SETTING_FLOORS, "n_features": max(self.min_features, 1)}
        for name in PIXEL_SETTINGS + COUNT_SETTINGS:
            v = getattr(self, name)
            scaled = max(v * k, floors.get(name, 1))
            setattr(out, name, int(round(scaled)) if isinstance(v, int) else float(scaled))
        return out
