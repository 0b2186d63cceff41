"""The knobs of a procedural campus (``CampusConfig``) and the bounds a user's numbers must keep."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mtgnav.config import ConfigError

Range = tuple[float, float]


_RANGES = (
    "road_width",
    "curb_width",
    "sidewalk_width",
    "verge_width",
    "crosswalk_width",
    "building_size",
    "apron_width",
    "plaza_size",
    "path_width",
    "tree_radius",
    "pond_size",
)
_PROBABILITIES = (
    "t_junction_prob",
    "verge_prob",
    "l_shape_prob",
    "loop_prob",
    "dogleg_prob",
    "path_tree_prob",
    "hedge_prob",
    "pond_prob",
    "parking_prob",
    "bike_rack_prob",
    "fence_prob",
)
_DENSITIES = (
    "building_density",
    "plaza_density",
    "hub_density",
    "dead_end_density",
    "tree_density",
    "bush_density",
    "bollard_row_density",
    "bench_density",
    "barrier_density",
    "alley_density",
    "hall_density",
)


# Bounds of a campus: it is generated from a user's numbers (``world generate --size``, a
# dataset config), and its grid and object counts follow from them.
MAX_SIZE_M = 5000.0  # [m] per side
MAX_CELLS = 64_000_000  # grid cells (64 MB of classes; 800 m x 800 m at 0.1 m)
MAX_DENSITY = 1000.0  # objects per hectare


@dataclass
class CampusConfig:
    """Size and density knobs of a procedural campus.

    Lengths are in metres, densities are counts per hectare (10,000 m^2) of the world unless
    noted, ranges are (low, high) and sampled uniformly, probabilities lie in [0, 1].
    """

    size_m: tuple[float, float] = (200.0, 200.0)  # (east-west, north-south) extent
    resolution: float = 0.1  # cell size
    road_spacing: float = 100.0  # mean distance between parallel roads
    road_width: Range = (6.0, 8.0)
    road_angle_jitter_deg: float = 5.0  # roads deviate this much from east-west / north-south
    t_junction_prob: float = 0.35  # share of further north-south roads ending at a T-junction
    curb_width: Range = (0.2, 0.3)
    sidewalk_width: Range = (1.5, 3.0)  # roadside sidewalks
    verge_prob: float = 0.3  # share of road sides with a grass strip between curb and sidewalk
    verge_width: Range = (1.0, 2.5)
    crosswalk_width: Range = (3.0, 4.5)
    crosswalk_spacing: float = 70.0  # mean interval of mid-block crosswalks along a road
    building_density: float = 3.0
    building_size: Range = (10.0, 40.0)
    l_shape_prob: float = 0.4
    apron_width: Range = (1.5, 3.0)  # sidewalk ring around a building
    plaza_density: float = 0.75
    plaza_size: Range = (10.0, 24.0)
    path_width: Range = (1.5, 3.0)  # lawn paths
    hub_density: float = 6.0  # extra lawn points that paths may branch at
    max_path_length: float = 60.0  # longest straight lawn path
    loop_prob: float = 0.25  # chance that a spare short path is added, closing a loop
    dogleg_prob: float = 0.4  # chance that a path runs as two axis-aligned legs
    dead_end_density: float = 2.0
    tree_density: float = 60.0  # lawn trees per hectare of lawn
    tree_radius: Range = (0.5, 1.5)  # radius of the blocked area around a trunk
    path_tree_prob: float = 0.35  # chance of a tree at each slot (every 6-14 m) along a path
    bush_density: float = 30.0  # bush patches per hectare of lawn
    hedge_prob: float = 0.3  # chance of a hedge along a building side or lawn path
    pond_prob: float = 0.5
    pond_size: Range = (8.0, 20.0)
    # Near obstacles (class OBSTACLE, painted over sidewalk only).
    bollard_row_density: float = 2.5  # rows of bollards along roadside sidewalks / plaza edges
    bench_density: float = 5.0  # benches beside lawn paths and on plazas
    parking_prob: float = 0.5  # chance that a plaza holds a row of parked cars
    bike_rack_prob: float = 0.5  # chance that a plaza holds a bike rack (3-8 bikes)
    fence_prob: float = 0.6  # chance that a dead-end path is closed by a fence or wall
    barrier_density: float = 3.0  # construction barriers across walkways
    alley_density: float = 1.5  # dead-end alleys, 2-4 m wide, running into a building wall
    hall_density: float = 0.5  # walled halls with doorways and a grid of columns

    def __post_init__(self) -> None:
        if len(self.size_m) != 2 or not all(math.isfinite(s) and s >= 40.0 for s in self.size_m):
            raise ConfigError(
                "CampusConfig.size_m must be two finite extents of at least 40 m, got "
                f"{self.size_m}"
            )
        if max(self.size_m) > MAX_SIZE_M:
            raise ConfigError(
                f"CampusConfig.size_m {self.size_m} exceeds the bound {MAX_SIZE_M:g} m per side"
            )
        if not (math.isfinite(self.resolution) and 0.0 < self.resolution <= 0.5):
            raise ConfigError(
                f"CampusConfig.resolution must lie in (0, 0.5] m, got {self.resolution}"
            )
        cells = (self.size_m[0] / self.resolution) * (self.size_m[1] / self.resolution)
        if cells > MAX_CELLS:
            raise ConfigError(
                f"CampusConfig: size_m {self.size_m} at resolution {self.resolution} m makes "
                f"{cells:,.0f} cells, more than the bound {MAX_CELLS:,}"
            )
        for name in _RANGES:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ConfigError(
                    f"CampusConfig.{name} must be a range 0 < low <= high, got {(lo, hi)}"
                )
        if self.curb_width[0] < self.resolution:
            raise ConfigError(
                f"CampusConfig.curb_width {self.curb_width} must be at least one cell "
                f"({self.resolution} m) "
                "so that every road stays fenced by curb cells"
            )
        for name in _PROBABILITIES:
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(
                    f"CampusConfig.{name} must lie in [0, 1], got {getattr(self, name)}"
                )
        for name in _DENSITIES:
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ConfigError(
                    f"CampusConfig.{name} must be a finite density >= 0, got {getattr(self, name)}"
                )
            if getattr(self, name) > MAX_DENSITY:
                raise ConfigError(
                    f"CampusConfig.{name} {getattr(self, name):g} exceeds the bound "
                    f"{MAX_DENSITY:g} per hectare"
                )
        if not self.road_spacing >= 30.0:
            raise ConfigError(
                f"CampusConfig.road_spacing must be at least 30 m, got {self.road_spacing}"
            )
        if not self.crosswalk_spacing > 0.0:
            raise ConfigError(
                f"CampusConfig.crosswalk_spacing must be positive, got {self.crosswalk_spacing}"
            )
        if not self.max_path_length >= 5.0:
            raise ConfigError(
                f"CampusConfig.max_path_length must be at least 5 m, got {self.max_path_length}"
            )
        if not 0.0 <= self.road_angle_jitter_deg <= 30.0:
            raise ConfigError(
                "CampusConfig.road_angle_jitter_deg must lie in [0, 30], got "
                f"{self.road_angle_jitter_deg}"
            )
