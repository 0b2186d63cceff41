"""Benchmark routes: the walkway graph of a map, its degraded copy and the route on it."""

import numpy as np
import pytest
from nav_worlds import hand_map, settings

from mtgnav.navigation import NavWorld
from mtgnav.navigation.routes import (
    DegradeConfig,
    degrade,
    degraded_route,
    graph_route,
    walkway_graph,
)
from mtgnav.world.classes import Cls


@pytest.fixture(scope="module")
def grid_world():
    """A 130 m square lawn with 3 m sidewalks every 25 m both ways (a 5 x 5 grid of junctions,
    40 walkways) and six 12 m dead-end spurs off its west side."""
    paint = []
    for k in range(5):
        c = 15.0 + 25.0 * k
        paint += [(Cls.SIDEWALK, 13.5, 116.5, c - 1.5, c + 1.5),
                  (Cls.SIDEWALK, c - 1.5, c + 1.5, 13.5, 116.5)]  # fmt: skip
    for y in (27.5, 52.5, 77.5, 102.5, 40.0, 90.0):
        paint.append((Cls.SIDEWALK, 1.0, 15.0, y - 1.5, y + 1.5))
    return NavWorld.build(hand_map((130.0, 130.0), paint, "grid"), settings(), seed=0)


def _dist_to_polyline(p, line):
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((p[:, None] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    foot = a[None] + t[..., None] * ab[None]
    return np.hypot(*(p[:, None] - foot).transpose(2, 0, 1)).min(axis=1)


def test_the_walkway_graph_follows_the_sidewalk_centre_lines(grid_world):
    g = walkway_graph(grid_world)
    deg = g.degree()
    assert len(g.edges) == 40 + 6  # the grid's walkways and the spurs
    assert (deg == 1).sum() == 6 and (deg >= 3).sum() == 25 - 4 + 4  # corners have spurs or not
    centres = 15.0 + 25.0 * np.arange(5)
    for e in g.edges:  # every point lies on a sidewalk's centre line (corners rounded)
        on = np.minimum(np.abs(e.points[:, 0, None] - centres).min(1),
                        np.abs(e.points[:, 1, None] - centres).min(1))  # fmt: skip
        spur = e.points[:, 0] < 14.0
        assert np.all(on[~spur] < 0.5)
        assert 2.0 <= e.width <= 3.6


def test_the_degraded_graph_drops_edges_and_small_paths_and_shifts_the_rest(grid_world):
    g = walkway_graph(grid_world)
    cfg = DegradeConfig()
    deg = g.degree()
    for seed in range(5):
        d = degrade(g, seed, cfg)
        small = {i for i, e in enumerate(g.edges) if e.length < 25 and 1 in (deg[e.a], deg[e.b])}
        assert len(small) == 6 and set(d.dropped_small) <= small
        rest = len(g.edges) - len(small)
        assert 0.10 * rest - 0.5 <= len(d.dropped_random) <= 0.20 * rest + 0.5
        assert not set(d.dropped_random) & small
        assert sorted(d.kept + d.dropped_small + d.dropped_random) == list(range(len(g.edges)))
        lateral = []
        for j, i in enumerate(d.kept):
            assert np.all((np.abs(d.offsets[j]) >= 3.0) & (np.abs(d.offsets[j]) <= 10.0))
            full = d.blend[j] >= 1
            lateral.append(_dist_to_polyline(d.graph.edges[j].points[full], g.edges[i].points))
            shift = d.graph.edges[j].points - g.edges[i].points
            step = np.hypot(*np.diff(shift, axis=0).T)  # smooth: no per-vertex noise
            seg = np.hypot(*np.diff(g.edges[i].points, axis=0).T)
            assert np.all(step <= 1.5 * seg)
        lateral = np.concatenate(lateral)
        assert np.all(lateral <= 10.5) and np.mean(lateral >= 2.9) > 0.85
    assert degrade(g, 3).dropped_random == degrade(g, 3).dropped_random  # seeded
    assert degrade(g, 3).dropped_random != degrade(g, 4).dropped_random


def test_the_route_runs_on_the_degraded_graph_not_the_true_walkways(grid_world):
    g = walkway_graph(grid_world)
    start, goal = np.array([15.0, 15.0]), np.array([115.0, 115.0])
    plan = degraded_route(g, start, goal, seed=2)
    assert not plan.fallback
    np.testing.assert_array_equal(plan.points[0], start)
    np.testing.assert_array_equal(plan.points[-1], goal)
    inner = plan.points[1:-1]
    centres = 15.0 + 25.0 * np.arange(5)
    off = np.minimum(np.abs(inner[:, 0, None] - centres).min(1),
                     np.abs(inner[:, 1, None] - centres).min(1))  # fmt: skip
    assert np.median(off) > 2.0  # metres off the true centre lines
    length = np.hypot(*np.diff(plan.points, axis=0).T).sum()
    assert 200.0 * 0.9 <= length <= 200.0 * 1.8  # a walkway route, not the 141 m diagonal


def test_a_disconnected_degraded_graph_falls_back_to_the_straight_line(grid_world):
    g = walkway_graph(grid_world)
    everything = DegradeConfig(drop_fraction=(0.95, 0.95), small_drop=1.0)
    plan = degraded_route(g, np.array([15.0, 15.0]), np.array([115.0, 115.0]), 0, everything)
    assert plan.fallback and len(plan.points) == 2
    assert graph_route(g, np.array([15.0, 15.0]), np.array([115.0, 115.0])).fallback is False
