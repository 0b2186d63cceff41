"""Benchmark worlds: solid obstacles for collisions, reachable pairs in the asked range."""

import math

import numpy as np
import pytest
from nav_worlds import settings

from mtgnav.navigation import NavigationError, NavWorld, sample_pairs
from mtgnav.navigation.world import load_world_map
from mtgnav.world.campus import CampusConfig


def test_walls_are_solid_and_the_lawn_is_not(room, lawn):
    assert room.solid_distance(np.array([2.5, 6.0])) == 0.0  # inside the wall
    assert room.solid_distance(np.array([6.0, 6.0])) == pytest.approx(3.0, abs=0.11)
    assert lawn.solid_distance(np.array([20.0, 6.0])) > 10.0  # grass is flat: no obstacle


def test_shortest_traversable_path_and_unreachable_goals(lane, lawn):
    assert lane.shortest_length(np.array([5.0, 6.0]), np.array([33.0, 6.0])) == pytest.approx(
        28.0, abs=0.3
    )
    with pytest.raises(NavigationError, match="cannot be reached"):
        lawn.shortest_length(np.array([3.0, 6.0]), np.array([39.0, 6.0]))
    with pytest.raises(NavigationError, match="not on traversable ground"):
        lawn.path_lengths(np.array([20.0, 6.0]))


@pytest.fixture(scope="module")
def campus():
    s = settings(campus=CampusConfig(size_m=(80.0, 80.0)))
    return NavWorld.build(load_world_map("5", s), s, seed=5)


def test_pairs_lie_in_the_distance_range_and_are_reachable(campus):
    pairs = sample_pairs(campus, 4, (20.0, 40.0), seed=3)
    for p in pairs:
        assert 20.0 <= p.straight <= 40.0 + 1e-6
        length = campus.shortest_length(np.array(p.start[:2]), np.array(p.goal))
        assert length == pytest.approx(p.shortest, abs=1e-3)
        assert p.shortest >= p.straight - 0.5  # a path is never shorter than the straight line
        assert -math.pi <= p.start[2] <= math.pi
    assert sample_pairs(campus, 4, (20.0, 40.0), seed=3) == pairs  # repeatable
    assert sample_pairs(campus, 4, (20.0, 40.0), seed=4) != pairs
    assert len({p.seed for p in pairs}) == 4  # each run its own pedestrians and noise


def test_a_distance_range_the_world_cannot_hold_is_refused(campus):
    with pytest.raises(NavigationError, match="no reachable goal"):
        sample_pairs(campus, 1, (500.0, 600.0), seed=0, attempts=3)
