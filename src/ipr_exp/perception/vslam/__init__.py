"""Stereo visual SLAM in the style of stereo ORB-SLAM, on a GTSAM back end (IV-SLAM's F)."""

from ipr_exp.perception.vslam.records import FrameLog, SubTrajectory
from ipr_exp.perception.vslam.settings import SlamSettings
from ipr_exp.perception.vslam.tracker import StereoSlam

__all__ = ["FrameLog", "SlamSettings", "StereoSlam", "SubTrajectory"]
