"""Choosing a split's sequences from what a dataset root holds by glob patterns: the one
rule every loader shares (below every loader, so none imports the split resolution)."""

from __future__ import annotations

import fnmatch
from pathlib import Path

from ipr_exp.data.errors import DataError


def match_patterns(names: list[str], patterns: list[str], split: str, root: Path,
                   what: str) -> list[str]:
    """The names matching a split's glob patterns, in pattern order; a pattern that matches
    nothing is an error naming it and what exists (``what``: "session", "eth3d pair")."""
    chosen: list[str] = []
    for pattern in patterns:
        hits = fnmatch.filter(names, pattern)
        if not hits:
            raise DataError(f"dataset.{split}: pattern '{pattern}' matches no {what} under "
                            f"'{root}' (found: {', '.join(names) or 'none'})")
        chosen.extend(h for h in hits if h not in chosen)
    return chosen
