"""Typed settings with ranges: what a component's parameter or a part's setting accepts.

A component states its settings' ranges in its own signature, ``min_back: Count = 20``
(``Annotated[int, Range(1)]``), and a part's plain settings in its settings dataclass
(``ipr_exp.settings``), so the range sits beside the code that relies on it. The CLI
reads these annotations at start-up (``ipr_exp.config_ranges``) and names the full key
of every value outside them, before anything is rendered or trained; without them a
negative epoch count or a fraction of 1.5 surfaced deep inside a stage.

Standard library only (``typing.Annotated``): every layer may import it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

INF = math.inf
#: the smallest "positive": a length, a rate or a scale that cannot be 0
TINY = 1e-9


@dataclass(frozen=True)
class Range:
    """The values a numeric setting accepts: ``lo <= value <= hi`` (each element of a
    list, each value of a dict); an ``int`` setting must also be a whole number.

    ``multiple_of`` / ``odd``: OpenCV-style constraints that OpenCV itself reports only
    as a C++ assertion. ``at_most``: the name of a sibling setting this one must not
    exceed (``min_depth_m`` / ``max_depth_m``). ``note``: appended to the message (what
    a special value means, e.g. "0 = automatic")."""

    lo: float = -INF
    hi: float = INF
    multiple_of: int | None = None
    odd: bool = False
    at_most: str | None = None
    note: str = ""

    def errors(self, key: str, value: Any, whole: bool) -> list[str]:
        """Messages for ``value`` (of the setting named ``key``) outside this range."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return []
        if not math.isfinite(value):
            return [f"{key}: {value} is not a finite number"]
        if whole and float(value) != int(value):
            return [f"{key}: {value} must be a whole number"]
        note = f" ({self.note})" if self.note else ""
        if not self.lo <= value <= self.hi:
            bounds = (f">= {self.lo:g}" if self.hi == INF else f"<= {self.hi:g}"
                      if self.lo == -INF else f"within [{self.lo:g}, {self.hi:g}]")
            return [f"{key}: {value} is out of range (must be {bounds}){note}"]
        if self.multiple_of and int(value) % self.multiple_of:
            return [f"{key}: {value} must be a multiple of {self.multiple_of}{note}"]
        if self.odd and int(value) % 2 == 0:
            return [f"{key}: {value} must be odd{note}"]
        return []


@dataclass(frozen=True)
class Nested:
    """A dict setting whose keys are the parameters of ``target`` (a dotted path):
    checked against that target's annotations like a component of its own."""

    target: str


#: a real number with no bound (a signed offset, a log-scale), stated as such so that
#: every numeric setting says what it accepts
Real = Annotated[float, Range()]
#: a count that cannot be zero (epochs, batch sizes, members, iterations)
Count = Annotated[int, Range(1)]
#: a count or size where 0 means "none", "all" or "automatic" (stated where it is used)
Size = Annotated[int, Range(0)]
#: a share, a probability or a fraction
Fraction = Annotated[float, Range(0, 1)]
#: a length, a rate, a scale: more than 0
Positive = Annotated[float, Range(TINY)]
#: a weight or a decay: 0 or more
NonNegative = Annotated[float, Range(0)]
#: a learning rate
LearningRate = Annotated[float, Range(1e-12, 10)]
#: a dropout probability (1 would drop everything)
DropoutP = Annotated[float, Range(0, 0.99)]
#: a frame or an image size in pixels that a network can take
ImageSize = Annotated[int, Range(8)]
