"""Worlds for the simulated robot's tests."""

from __future__ import annotations

import numpy as np

from mtgnav.world import Cls, SemanticMap


def grid_campus() -> SemanticMap:
    """60 m x 60 m of grass with a grid of 3 m sidewalks, a diagonal path and a road."""
    res = 0.1
    n = 600
    cls = np.full((n, n), int(Cls.GRASS), dtype=np.uint8)
    c = (np.arange(n) + 0.5) * res
    for k in (5.0, 20.0, 40.0, 55.0):
        cls[np.abs(c - k) < 1.5, :] = Cls.SIDEWALK
        cls[:, np.abs(c - k) < 1.5] = Cls.SIDEWALK
    diag = np.abs(c[None, :] - c[:, None]) < 1.0
    cls[diag] = Cls.SIDEWALK
    road = np.abs(c - 30.0) < 3.0
    cls[road, :] = Cls.ROAD
    cls[np.ix_(road, np.abs(c - 20.0) < 1.5)] = Cls.CROSSWALK
    return SemanticMap(cls, res, (100.0, -50.0), "campus")
