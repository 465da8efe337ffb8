"""The paper's depth failure, which every part that scores depth shares: a pixel fails
when its depth error exceeds tau = 1 m, within a 20 m range (REFERENCE.md section 2).
``conf``'s ``failure`` node holds these; the evaluation configs interpolate them."""

from __future__ import annotations

#: tau: a depth error over this is a failure (m)
FAILURE_THRESHOLD_M = 1.0
#: ground truth beyond this is out of range, not scored (m)
MAX_DEPTH_M = 20.0
