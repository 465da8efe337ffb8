"""The two environments' layouts and palettes: City trains, Neighborhood is out of distribution."""

from __future__ import annotations

from dataclasses import dataclass

from .trajectory import GridSpec


@dataclass(frozen=True)
class EnvStyle:
    """Layout and palette of one environment."""

    n: int
    block: float
    road_w: float
    lane_offset: float
    sidewalk: float
    asphalt_tone: float

    @property
    def pitch(self) -> float:
        """Distance between neighbouring intersections: one block plus one road."""
        return self.block + self.road_w

    @property
    def ground_cells(self) -> int:
        """Grid cells the ground plane spans: the street grid plus a ring of blocks."""
        return self.n + 2


STYLES = {
    "city": EnvStyle(n=4, block=44.0, road_w=12.0, lane_offset=1.5, sidewalk=4.0,
                     asphalt_tone=0.30),
    "neighborhood": EnvStyle(n=4, block=38.0, road_w=9.0, lane_offset=1.5, sidewalk=2.0,
                             asphalt_tone=0.36),
}


def grid_for(env: str) -> GridSpec:
    """The street grid routes are planned on; the same one the town is built around."""
    st = STYLES[env]
    return GridSpec(n=st.n, pitch=st.pitch, road_w=st.road_w, lane_offset=st.lane_offset)
