"""The labeler L_F of the paper: what F logged (an observation and F's estimate from it)
plus a supervision F never sees at run time -> error samples, the training data of the
introspection function I_F.

Every labeler says which supervision it uses (``reference``: the name of the depth map,
trajectory or other signal it trusts) and turns one logged estimate with that
supervision into error samples (:meth:`Labeler.error_samples`). What an error sample is
depends on F: a label per image patch, a signed error per pixel, a normalised
reprojection error per image feature. Experiments build labelers from
``conf/labeler/*.yaml`` (``_target_``), so another labeler is a config switch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any


class Labeler(ABC):
    """L_F: (observation, estimate, supervision) -> error samples."""

    #: the supervision this labeler compares F's estimate against, named as the logged
    #: frame or session holds it (e.g. ``supervisory``, ``depth``, ``reference_poses``)
    reference: str

    def supervision_of(self, logged: Any) -> Any:
        """The supervision of a logged frame or session (None where it has none)."""
        return getattr(logged, self.reference, None)

    @abstractmethod
    def error_samples(self, estimate: Any, supervision: Any, **observation: Any) -> Any:
        """Error samples of one logged estimate of F against its supervision;
        ``observation`` is what else of the logged input the rule needs (camera, patch
        layout, timestamps)."""


__all__ = ["Labeler"]
