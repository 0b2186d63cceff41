"""Campus and local-grid sizes are checked against stated bounds before a grid is allocated
(``world generate --size 1e9`` used to end in a segmentation fault)."""

import pytest

from mtgnav.config import ConfigError
from mtgnav.world.campus import CampusConfig
from mtgnav.world.localgrid import LocalGridConfig


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"size_m": (1e9, 1e9)}, r"CampusConfig.size_m .* exceeds the bound 5000 m per side"),
        ({"size_m": (4000.0, 4000.0)}, "cells, more than the bound 64,000,000"),
        ({"tree_density": 1e9}, "CampusConfig.tree_density 1e\\+09 exceeds the bound 1000"),
        ({"resolution": 0.0}, "CampusConfig.resolution must lie in"),
    ],
)
def test_campus_sizes_are_bounded(fields, message):
    with pytest.raises(ConfigError, match=message):
        CampusConfig(**fields)


def test_a_large_but_reasonable_campus_is_accepted():
    CampusConfig(size_m=(800.0, 800.0))
    CampusConfig(size_m=(4000.0, 4000.0), resolution=0.5, curb_width=(0.5, 0.6))


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"resolution": 1e-6}, "cells at resolution 1e-06 m, more than the bound 4,000,000"),
        ({"resolution": float("nan")}, "LocalGridConfig.resolution"),
        ({"x_range": (0.0, float("inf"))}, "LocalGridConfig.x_range"),
    ],
)
def test_local_grid_sizes_are_bounded(fields, message):
    with pytest.raises(ConfigError, match=message):
        LocalGridConfig(**fields)
