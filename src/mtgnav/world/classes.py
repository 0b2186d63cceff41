"""Semantic classes of a traversability map and the robot profiles that decide what is traversable.

Class indices are stable: they are what our lossless class-index PNGs store on disk.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Cls(IntEnum):
    """Semantic class of one map cell."""

    UNKNOWN = 0  # not mapped (black or transparent in GND maps)
    SIDEWALK = 1  # sidewalks, concrete, plazas, ramps
    CROSSWALK = 2
    GRASS = 3
    ROAD = 4  # driveways and roads with traffic
    BUILDING = 5
    TREE = 6  # trunk footprint and the canopy area that blocks a robot
    BUSH = 7
    CURB = 8  # curbs and stairs
    WATER = 9
    OBSTACLE = 10  # street furniture, parked vehicles, fences, barriers, columns: solid


NUM_CLASSES = len(Cls)
CLASS_NAMES: tuple[str, ...] = tuple(c.name.lower() for c in Cls)

# Display colours (RGB) for figures; not the GND legend (see world.io for that).
CLASS_COLORS: np.ndarray = np.array(
    [
        (40, 40, 40),  # unknown
        (235, 235, 230),  # sidewalk
        (185, 195, 225),  # crosswalk
        (120, 190, 100),  # grass
        (90, 110, 160),  # road
        (190, 70, 60),  # building
        (40, 120, 50),  # tree
        (90, 150, 70),  # bush
        (230, 190, 60),  # curb / stairs
        (70, 140, 220),  # water
        (150, 60, 160),  # obstacle
    ],
    dtype=np.uint8,
)

# Robot profiles: the classes each robot may drive on. Roads carry traffic and are never
# traversable. `sidewalk` is what the authors' data used (white regions of the GND maps only).
PROFILES: dict[str, frozenset[Cls]] = {
    "sidewalk": frozenset({Cls.SIDEWALK, Cls.CROSSWALK}),
    "offroad": frozenset({Cls.SIDEWALK, Cls.CROSSWALK, Cls.GRASS}),
    "legged": frozenset({Cls.SIDEWALK, Cls.CROSSWALK, Cls.GRASS, Cls.CURB}),
}


def traversable_lut(profile: str) -> np.ndarray:
    """Boolean lookup table (NUM_CLASSES,) that is True for the classes ``profile`` may cross."""
    if profile not in PROFILES:
        raise ValueError(f"unknown robot profile {profile!r}; choose one of {sorted(PROFILES)}")
    lut = np.zeros(NUM_CLASSES, dtype=bool)
    for c in PROFILES[profile]:
        lut[int(c)] = True
    return lut
