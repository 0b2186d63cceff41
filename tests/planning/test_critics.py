"""The critics, each worked out by hand, and the manager that sums them."""

import math

import numpy as np
import pytest

from mtgnav.config import ConfigError, from_dict
from mtgnav.planning.critics import (
    Clearance,
    Confidence,
    CriticConfig,
    DeadEnd,
    PathContext,
    Progress,
    RouteFollow,
    Traversability,
    Visited,
    choose,
    evaluate,
    paper_critics,
)

# Three straight paths of 4 waypoints, 10 m long: ahead, left, right.
ENDS = np.array([[10.0, 0.0], [0.0, 10.0], [0.0, -10.0]])
TRAJS = np.linspace(0.25, 1.0, 4)[None, :, None] * ENDS[:, None, :]  # (3, 4, 2)
LENGTH = np.full(3, 10.0)


def ctx(**kw) -> PathContext:
    kw.setdefault("clear_length", LENGTH.copy())
    return PathContext(TRAJS, path_length=LENGTH, **kw)


def test_clearance_vetoes_paths_blocked_within_its_check_length_or_too_short():
    c = ctx(clear_length=np.array([10.0, 5.0, 3.0]))
    assert Clearance().score(c).tolist() == [0.0, math.inf, math.inf]  # whole path
    assert Clearance(length=4.0).score(c).tolist() == [0.0, 0.0, math.inf]  # first 4 m
    short = PathContext(TRAJS, LENGTH, np.array([10.0, 0.5, 10.0]))
    assert Clearance(min_length=1.0).score(short).tolist() == [0.0, math.inf, 0.0]


def test_progress_is_the_distance_from_the_last_waypoint_to_the_target():
    cost = Progress().score(ctx(target=np.array([10.0, 2.0])))
    assert cost == pytest.approx([2.0, math.hypot(10.0, 8.0), math.hypot(10.0, 12.0)])
    assert Progress().score(ctx()).tolist() == [0.0, 0.0, 0.0]  # no target


def test_route_is_the_mean_clipped_distance_of_the_waypoints_from_the_way_ahead():
    # the way ahead runs 2 m left of the ahead path and on beyond its end
    way = np.array([[0.0, 2.0], [30.0, 2.0]])
    cost = RouteFollow(radius=6.0).score(ctx(route=way))
    # ahead: 2 m off everywhere; left: 0.5, 3, 5.5, 6 (clipped from 8); right: 4.5, then 6s
    assert cost == pytest.approx([2.0, (0.5 + 3.0 + 5.5 + 6.0) / 4, (4.5 + 18.0) / 4])
    # at a junction the branch the route takes wins: it turns left 2 m ahead (3-10 m off)
    fork = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 20.0]])
    cost = RouteFollow().score(ctx(route=fork))
    assert cost == pytest.approx([(0.5 + 3.0 + 5.5 + 8.0) / 4, 2.0, (2.5 + 5 + 7.5 + 10) / 4])
    assert RouteFollow().score(ctx()).tolist() == [0.0, 0.0, 0.0]  # no way: no-op


def test_visited_is_the_share_of_waypoints_near_places_visited_before():
    # ahead: waypoints (2.5, 0), (5, 0), (7.5, 0), (10, 0); a place at (5, 0.5), radius 1
    cost = Visited(radius=1.0).score(ctx(visited=np.array([[5.0, 0.5]])))
    assert cost.tolist() == [0.25, 0.0, 0.0]
    assert Visited().score(ctx()).tolist() == [0.0, 0.0, 0.0]


def test_dead_end_vetoes_paths_ending_near_one_softly():
    dead = np.array([[11.0, 1.0]])  # 1.4 m from the ahead path's end
    assert DeadEnd(radius=2.0).score(ctx(dead_ends=dead)).tolist() == [math.inf, 0.0, 0.0]
    assert DeadEnd(radius=1.0).score(ctx(dead_ends=dead)).tolist() == [0.0, 0.0, 0.0]
    # soft: when the dead end's path is the only clear one, it stays allowed
    only = ctx(clear_length=np.array([10.0, 0.0, 0.0]), dead_ends=dead)
    cost, hard = evaluate([Clearance(), DeadEnd(radius=2.0)], only)
    assert cost.tolist() == [0.0, math.inf, math.inf] and hard.tolist() == [False, True, True]


def test_confidence_ranks_paths_from_the_most_confident():
    cost = Confidence().score(ctx(confidence=np.array([0.2, 0.6, 1.0])))
    assert cost == pytest.approx([1.0, 0.5, 0.0])
    assert Confidence().score(ctx()).tolist() == [0.0, 0.0, 0.0]


def test_traversability_reads_the_generators_off_walkway_share_when_reported():
    cost = Traversability().score(ctx(offwalk=np.array([0.0, 0.5, 1.0])))
    assert cost.tolist() == [0.0, 0.5, 1.0]
    assert Traversability().score(ctx()).tolist() == [0.0, 0.0, 0.0]  # not reported: no-op


def test_the_manager_sums_weighted_costs_over_allowed_paths():
    c = ctx(target=np.array([6.0, 6.0]), offwalk=np.array([1.0, 0.0, 0.0]))
    # progress: ahead and left both end 7.21 m from (6, 6); right 16.49 m
    paper = paper_critics()
    chosen, cost, _ = choose(paper, c, tie_margin=0.0)
    assert cost == pytest.approx([math.hypot(4, 6), math.hypot(6, 4), math.hypot(6, 16)])
    assert chosen == 0  # a tie: the first
    walk = [*paper, Traversability(weight=2.0)]
    chosen, cost, _ = choose(walk, c, tie_margin=0.0)
    assert chosen == 1 and cost[0] == pytest.approx(math.hypot(4, 6) + 2.0)
    # near ties broken by confidence
    conf = ctx(target=np.array([6.0, 6.0]), confidence=np.array([0.1, 0.9, 0.5]))
    assert choose(paper, conf, tie_margin=0.5)[0] == 1
    # nothing allowed
    blocked = ctx(target=np.array([6.0, 6.0]), clear_length=np.zeros(3))
    assert choose(paper, blocked)[0] is None


def test_critics_are_configured_by_name_from_plain_data():
    cfg = from_dict(CriticConfig, {"name": "visited", "weight": 3.0, "radius": 1.5})
    critic = cfg.build()
    assert isinstance(critic, Visited) and critic.weight == 3.0 and critic.radius == 1.5
    with pytest.raises(ConfigError, match="bogus"):
        from_dict(CriticConfig, {"name": "bogus"})
    with pytest.raises(ConfigError, match="weight must be >= 0"):
        CriticConfig("progress", weight=-1.0)
