"""The SLAM comparison's method names, their table order and which oracle a learned cost's
share of the gain is read against (light: the report reads it without the tracker)."""

from __future__ import annotations

from collections.abc import Iterable

ORB_SLAM = "ORB-SLAM"
IV_SLAM = "IV-SLAM"
ORACLE = "IV-SLAM (oracle cost)"
POSE_ORACLE = "IV-SLAM (pose oracle)"
#: the methods' order in every table
METHOD_ORDER = (ORB_SLAM, IV_SLAM, ORACLE, POSE_ORACLE)
#: the oracle rows, the sharper first (docs/IVSLAM.md)
ORACLES = (POSE_ORACLE, ORACLE)


def headroom_oracle(methods: Iterable[str]) -> str | None:
    """The oracle row a learned cost's share of the gain is read against: the pose oracle
    where present, else the map-point oracle."""
    present = set(methods)
    return next((m for m in ORACLES if m in present), None)
