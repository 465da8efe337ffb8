"""Dataset access: on-disk format (docs/FORMAT.md), calibration, registration, sequences."""

from ipr_exp.data.calib import StereoCalib, read_calib, write_calib
from ipr_exp.data.errors import DataError
from ipr_exp.data.io import (
    atomic_write_bytes,
    atomic_write_text,
    read_depth_png,
    read_json,
    read_poses,
    read_rgb_png,
    read_tags_png,
    read_times,
    write_depth_png,
    write_json_atomic,
    write_poses,
    write_rgb_png,
    write_tags_png,
    write_times,
)
from ipr_exp.data.kitti import load_kitti_odometry
from ipr_exp.data.registration import register_depth
from ipr_exp.data.sequence import Frame, Sequence
from ipr_exp.data.session_scan import load_dataset
from ipr_exp.data.sim_format import load_sequence

__all__ = [
    "DataError",
    "Frame",
    "Sequence",
    "StereoCalib",
    "atomic_write_bytes",
    "atomic_write_text",
    "load_dataset",
    "load_kitti_odometry",
    "load_sequence",
    "read_calib",
    "read_depth_png",
    "read_json",
    "read_poses",
    "read_rgb_png",
    "read_tags_png",
    "read_times",
    "register_depth",
    "write_calib",
    "write_depth_png",
    "write_json_atomic",
    "write_poses",
    "write_rgb_png",
    "write_tags_png",
    "write_times",
]
