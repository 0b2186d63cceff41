"""Worlds for the simulated robot's tests (see sim_worlds)."""

from __future__ import annotations

import pytest
from sim_worlds import grid_campus

from mtgnav.world import SemanticMap


@pytest.fixture(scope="module")
def campus() -> SemanticMap:
    return grid_campus()
