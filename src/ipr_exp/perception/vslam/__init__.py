"""Stereo visual SLAM in the style of stereo ORB-SLAM, on a GTSAM back end (IV-SLAM's F)."""

from ipr_exp.perception.vslam.tracker import FrameLog, SlamSettings, StereoSlam, SubTrajectory

__all__ = ["FrameLog", "SlamSettings", "StereoSlam", "SubTrajectory"]
