"""Range checks of every numeric setting of the parts' components, at start-up.

The simulator's settings have a schema with ranges (``sim/config.py``); the parts'
components (perception functions, labelers, introspection functions, schedules) are
open dicts handed to their ``_target_``, so a negative epoch count or a fraction of 1.5
would otherwise surface deep inside a stage, after rendering and training. Every numeric
leaf is checked: by the first rule whose pattern matches its key, else by the default
(finite and not negative; 0 means "all" or "automatic" for several counts).
"""

from __future__ import annotations

import math
from fnmatch import fnmatchcase
from typing import Any

from omegaconf import DictConfig, ListConfig

INF = math.inf

#: (key pattern, lowest, highest, must be whole); first match wins
RULES: tuple[tuple[str, float, float, bool], ...] = (
    # settings where a negative value means something (OpenCV: -1 = check disabled)
    ("*.disp12_max_diff", -1, INF, True),
    # IV-SLAM's repeats and oracle (0 noise: no sensor noise; quantiles in [0, 1])
    ("*.repeats.noise_std", 0, 255, False), ("*.repeats.count", 1, INF, True),
    ("*.repeats.workers", 1, INF, True), ("*.repeats.bootstrap", 1, INF, True),
    ("*.repeats.start_step_frames", 0, INF, True), ("*.oracle.*_quantile", 0, 1, False),
    ("*.testbed.frames_per_session", 2, INF, True),
    # conformal bounds: nominal coverages strictly inside (0, 1), ACI's step in (0, 1]
    ("*.conformal.levels", 1e-6, 1 - 1e-6, False), ("*.conformal.aci_gamma", 1e-6, 1, False),
    ("*.conformal.sessions", 1, INF, True), ("*.conformal.frames_per_session", 0, INF, True),
    ("*.conformal.min_tag_pixels", 1, INF, True),
    # IVOA's operating point: a missed obstacle costs at least a false one
    ("*.missed_obstacle_cost", 1, INF, False),
    # fractions and probabilities
    ("*frac", 0, 1, False), ("*fraction", 0, 1, False), ("*.dropout", 0, 0.99, False),
    ("*_share", 0, 1, False), ("*.momentum", 0, 1, False), ("*.p_threshold", 0, 1, False),
    ("*.kf_ref_ratio", 0, 1, False), ("*.stereo_ratio", 0, 1, False),
    ("*.pnp_ratio", 0, 1, False), ("*.recheck_ratio", 0, 1, False),
    ("*.min_failure_rate", 0, 1, False), ("*.max_failure_rate", 0, 1, False),
    ("*.uniqueness_ratio", 0, 100, True), ("*.export_center", 0, 1, False),
    # ORB's pyramid: each level smaller than the last
    ("*.scale_factor", 1.01, 4, False),
    ("*.n_levels", 1, 16, True),
    # counts and sizes that cannot be zero
    ("*epochs", 1, INF, True), ("*batch_size", 1, INF, True), ("*.members", 1, INF, True),
    ("*introspection_members", 1, INF, True), ("*stereo_members", 1, INF, True),
    ("*.samples", 1, INF, True),
    ("*num_threads", 0, INF, True), ("*.threads", 1, INF, True), ("*.devices", 1, INF, True),
    ("*.num_nodes", 1, INF, True), ("*.runs", 1, INF, True), ("*channels", 1, INF, True),
    ("*.hidden", 1, INF, True), ("*.input_size", 8, INF, True), ("*.input_width", 8, INF, True),
    ("*.max_disp", 1, INF, True), ("*.downsample", 1, INF, True), ("*.stem_stride", 1, INF, True),
    ("*.lga_kernel", 1, INF, True), ("*.block_size", 1, 255, True),
    ("*.n_features", 1, INF, True), ("*.patch_size*", 1, INF, True), ("*stride_px", 1, INF, False),
    ("*.patch_ref_size", 1, INF, True), ("*.stereo_crop", 8, INF, True),
    ("*.crop_height", 8, INF, True), ("*.crop_width", 8, INF, True),
    ("*iterations", 1, INF, True), ("*.ba_rounds", 1, INF, True), ("*.cell_px", 1, INF, True),
    ("*.reference_width", 1, INF, True), ("*.reliability_bins", 1, INF, True),
    ("*.easy.sessions", 1, INF, True), ("*.ranking_shuffles", 1, INF, True),
    ("*.log_every_n_steps", 1, INF, True), ("*.eval_frames_per_session", 1, INF, True),
    ("*.dof", 1, INF, True), ("*.k_min", 2, INF, True), ("*.k_max", 2, INF, True),
    ("*.max_points", 2, INF, True), ("*.perplexity", 1, INF, False),
    # lengths, distances and rates that must be positive
    ("*lr", 1e-12, 10, False), ("*_m", 1e-9, INF, False), ("*_px", 1e-9, INF, False),
    ("*.delta_m", 1e-9, INF, False), ("*.context", 1, INF, False),
    ("*.width_mult", 1e-3, INF, False), ("*_baselines", 1e-9, INF, False),
    ("*_std", 1e-12, INF, False), ("*.chi2_gate", 1e-9, INF, False),
    ("*.min_back", 1, INF, True), ("*.max_back", 1, INF, True),
)

#: pairs whose first value must not exceed the second (per component)
ORDERED_PAIRS: tuple[tuple[str, str], ...] = (
    ("min_depth_m", "max_depth_m"), ("k_min", "k_max"), ("min_back", "max_back"),
    ("min_failure_rate", "max_failure_rate"), ("low_quantile", "high_quantile"),
)


def _rule(key: str) -> tuple[float, float, bool]:
    for pattern, lo, hi, whole in RULES:
        if fnmatchcase(key, pattern):
            return lo, hi, whole
    return 0, INF, False


def _leaves(node: Any, key: str) -> list[tuple[str, Any]]:
    if isinstance(node, DictConfig):
        return [leaf for k in node if not str(k).startswith("_")
                for leaf in _leaves(node[k], f"{key}.{k}")]
    if isinstance(node, ListConfig):
        return [leaf for item in node for leaf in _leaves(item, key)]
    return [(key, node)]


def _bad(key: str, value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    lo, hi, whole = _rule(key)
    if not math.isfinite(value):
        return f"{key}: {value} is not a finite number"
    if whole and float(value) != int(value):
        return f"{key}: {value} must be a whole number"
    if not lo <= value <= hi:
        bounds = f">= {lo:g}" if hi == INF else f"within [{lo:g}, {hi:g}]"
        return f"{key}: {value} is out of range (must be {bounds})"
    return None


def range_errors(node: DictConfig, where: str) -> list[str]:
    """Every out-of-range numeric setting under ``node`` (a part's config), as messages
    naming the full key; empty when all is well."""
    errors = [msg for key, value in _leaves(node, where) if (msg := _bad(key, value))]
    for key, group in _groups(node, where):
        errors += _order_errors(group, key) + _sgbm_errors(group, key)
    return errors


def _groups(node: Any, where: str) -> list[tuple[str, DictConfig]]:
    """Every config group under ``node`` (itself included), with its full key."""
    if not isinstance(node, DictConfig):
        return []
    return [(where, node)] + [g for k in node if not str(k).startswith("_")
                              for g in _groups(node[k], f"{where}.{k}")]


def _order_errors(group: DictConfig, where: str) -> list[str]:
    out = []
    for lo_key, hi_key in ORDERED_PAIRS:
        lo, hi = group.get(lo_key), group.get(hi_key)
        if isinstance(lo, int | float) and isinstance(hi, int | float) and lo > hi:
            out.append(f"{where}.{lo_key}: {lo} exceeds {where}.{hi_key} ({hi})")
    return out


def _sgbm_errors(group: DictConfig, where: str) -> list[str]:
    """OpenCV's own constraints on SGBM, which it reports only as a C++ assertion."""
    if "num_disparities" not in group or "block_size" not in group:
        return []
    out = []
    nd, bs = group.get("num_disparities"), group.get("block_size")
    if isinstance(nd, int) and nd % 16:
        out.append(f"{where}.num_disparities: {nd} must be a multiple of 16 (0 = "
                   "automatic, from the image width)")
    if isinstance(bs, int) and bs % 2 == 0:
        out.append(f"{where}.block_size: {bs} must be odd")
    return out
