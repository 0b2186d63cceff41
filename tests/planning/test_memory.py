"""The navigator's memory: places every few metres, dead ends, frontiers, the best branch."""

import math

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.planning.memory import MemoryConfig, PlaceGraph


def test_a_node_every_few_metres_joined_in_the_order_driven():
    g = PlaceGraph(MemoryConfig(spacing=3.0, recent=5.0))
    for x in np.arange(0.0, 10.01, 0.5):  # 10 m east
        g.visit(np.array([x, 0.0]), odometer=x)
    assert np.asarray(g.nodes)[:, 0].tolist() == [0.0, 3.5, 7.0]
    assert g.edges == [(0, 1), (1, 2)]
    # only nodes made more than `recent` metres of driving ago count as visited before
    assert g.visited(10.0).tolist() == [[0.0, 0.0], [3.5, 0.0]]
    g.visit(np.array([3.0, 0.5]), odometer=20.0)  # back near the second node: no new one
    assert len(g.nodes) == 3 and g.current == 1


def test_frontiers_are_remembered_away_from_nodes_dead_ends_and_each_other():
    g = PlaceGraph(MemoryConfig(spacing=3.0, dead_end_radius=6.0, frontier_gap=5.0))
    g.visit(np.array([0.0, 0.0]), 0.0)
    g.add_frontiers(np.array([[1.0, 1.0], [10.0, 10.0], [12.0, 10.0], [-20.0, 0.0]]))
    # (1, 1) is a visited place; (12, 10) merges with (10, 10)
    assert np.asarray(g.frontiers).tolist() == [[10.0, 10.0], [-20.0, 0.0]]
    g.add_dead_end(np.array([-18.0, 0.0]))  # forgets the frontier 2 m from it
    assert np.asarray(g.frontiers).tolist() == [[10.0, 10.0]]
    g.visit(np.array([9.0, 9.0]), 15.0)  # reached: forgotten
    assert g.frontiers == []


def test_the_best_frontier_is_nearest_the_goal_counting_the_way_there():
    g = PlaceGraph(MemoryConfig(detour_weight=0.5))
    g.add_frontiers(np.array([[0.0, 20.0], [30.0, 0.0]]))
    here, goal = np.array([0.0, 0.0]), np.array([40.0, 20.0])
    # (0, 20): 40 + 0.5 * 20 = 50; (30, 0): 22.4 + 0.5 * 30 = 37.4
    assert g.best_frontier(here, goal).tolist() == [30.0, 0.0]
    assert PlaceGraph().best_frontier(here, goal) is None


def test_its_config_is_checked():
    with pytest.raises(ConfigError, match="spacing"):
        MemoryConfig(spacing=0.0)


def corridor() -> PlaceGraph:
    """A scripted small world: the robot drives 24 m east down a corridor that ends; at x = 9
    it saw a side branch open to the north, ending at (9, 12)."""
    g = PlaceGraph(MemoryConfig(spacing=3.0, detour_weight=0.5))
    for x in np.arange(0.0, 24.01, 0.5):
        g.visit(np.array([x, 0.0]), odometer=x)
        if x == 9.0:
            g.add_frontiers(np.array([[9.0, 12.0]]))
    return g


def test_the_way_to_a_frontier_leads_back_along_the_places_driven_then_out():
    g = corridor()  # places at x = 0, 3.5, ..., 21; the robot at 24 is at the place at 21
    way = g.way_to(np.array([9.0, 12.0]))
    # back west through the places to the one the branch was seen from (x = 7), then north
    assert way[:, 0].tolist() == [21.0, 17.5, 14.0, 10.5, 7.0, 9.0]
    assert way[-1].tolist() == [9.0, 12.0] and (way[:-1, 1] == 0.0).all()
    # its length is what the frontier costs: 3 m to the place, 14 m back, 12.2 m out
    assert g.way_lengths(np.array([24.0, 0.0])) == pytest.approx([3 + 14 + math.hypot(2, 12)])


def test_the_best_frontier_counts_the_way_along_the_graph_not_the_straight_line():
    g = corridor()
    # a branch seen from the start beyond the corridor's wall: 8 m from the robot in a
    # straight line, but 3 + 21 + 25.3 m along the way there
    g.frontiers.append(np.array([24.0, 8.0]))
    g.seen_from.append(0)
    here, goal = np.array([24.0, 0.0]), np.array([24.0, 20.0])
    # (9, 12): 17 + 0.5 * 29.2 = 31.6; (24, 8): 12 + 0.5 * 49.3 = 36.6
    assert g.best_frontier(here, goal).tolist() == [9.0, 12.0]
    # counted in a straight line (no places: no way) the wall's far side would win
    g.current = None
    assert g.best_frontier(here, goal).tolist() == [24.0, 8.0]
