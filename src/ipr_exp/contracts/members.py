"""Conventions of a part's member nets (F's Ensemble members, the introspection nets of
IPr-Ensemble): where their files are listed and how their seeds follow from the run's."""

from __future__ import annotations

#: perceive/<this>: the files holding the stereo-net members perceive used
MEMBERS_FILE = "stereo_members.json"
#: seeds of nets trained from one run seed are this far apart (members, introspection nets)
MEMBER_SEED_STRIDE = 1000


def member_seeds(run_seed: int, members: int, offset: int = 0) -> list[int]:
    """The seed of each of ``members`` nets trained from ``run_seed`` (``offset``: a family
    of nets of its own, e.g. IPr's introspection nets)."""
    return [int(run_seed) + int(offset) + MEMBER_SEED_STRIDE * m for m in range(int(members))]
