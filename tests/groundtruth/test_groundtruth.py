"""Ground-truth specs on hand-made walkways: which paths exist, where they go, what they obey."""

from __future__ import annotations

import numpy as np
import pytest

from mtgnav.config import ConfigError, from_dict
from mtgnav.geometry import pairwise_hausdorff
from mtgnav.groundtruth import GroundTruthConfig, GroundTruthPlanner
from mtgnav.spec import TaskSpec
from mtgnav.world import Cls, to_map_frame
from mtgnav.world.grid import sample_field

S, CW, ROAD, BLD = Cls.SIDEWALK, Cls.CROSSWALK, Cls.ROAD, Cls.BUILDING
STRAIGHT = [(-5, 35, -1.5, 1.5, S)]
T_JUNCTION = [(-5, 9.5, -1.5, 1.5, S), (6.5, 9.5, -30, 30, S)]
CROSS = [(-5, 35, -1.5, 1.5, S), (6.5, 9.5, -30, 30, S)]
POSES = [(0.0, 0.0, 0.0), (12.3, -4.1, 2.0)]


def plan(make_scene, rects, pose=(0.0, 0.0, 0.0), at=(0.0, 0.0), profile="sidewalk", **cfg):
    """(map, planner, ground truth) on the scene ``rects`` built around ``pose``, for the robot
    at ``at`` (robot-frame offset from ``pose``); ``cfg``: GroundTruthConfig fields."""
    m = make_scene(rects, pose)
    planner = GroundTruthPlanner(m, TaskSpec(profile=profile), GroundTruthConfig(**cfg))
    robot = np.array([*to_map_frame(np.array(at), np.array(pose)), pose[2]])
    return m, planner, planner.plan(robot)


def assert_valid_paths(m, planner, gt, pose):
    """Shapes, arc length, traversability and clearance of every raw path."""
    task = planner.task
    n, length = task.n_waypoints, task.horizon
    assert gt.paths.shape[1:] == (n, 2) and gt.raw_paths.shape[1:] == (n, 2)
    assert gt.paths.dtype == np.float32 and len(gt.targets) == len(gt.raw_paths)
    for p in gt.raw_paths:
        poly = np.concatenate([[[0.0, 0.0]], p])
        seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        # Equal arc-length steps from the origin (excluded); chords shorten a little at turns.
        assert length - 0.5 < seg.sum() <= length + 1e-3
        assert np.all((seg > 0.8 * length / n) & (seg <= length / n + 1e-3))
        xy = to_map_frame(p.astype(np.float64), np.array(pose))
        assert np.isin(m.lookup(xy), [int(S), int(CW)]).all()
        clearance = sample_field(m, m.distance_field(task.profile), xy)
        assert clearance.min() >= task.robot_radius - 0.15


@pytest.mark.parametrize("pose", POSES)
def test_straight_corridor_has_one_path_straight_ahead(make_scene, pose):
    m, planner, gt = plan(make_scene, STRAIGHT, pose)
    assert gt.reachable and gt.paths.shape == (1, 16, 2)
    assert len(gt.raw_paths) >= 3  # several targets across the walkway merged into one
    np.testing.assert_allclose(gt.paths[0, -1], [15.0, 0.0], atol=0.4)
    assert np.abs(gt.paths[0, :, 1]).max() < 0.5
    assert_valid_paths(m, planner, gt, pose)


@pytest.mark.parametrize("pose", POSES)
def test_t_junction_has_left_and_right_paths_only(make_scene, pose):
    m, planner, gt = plan(make_scene, T_JUNCTION, pose)
    assert gt.paths.shape == (2, 16, 2)
    right, left = gt.paths  # ordered right to left
    for p, side in ((right, -1), (left, 1)):
        assert 6.5 < p[-1, 0] < 9.5 and 6.0 < side * p[-1, 1] < 8.5
        assert np.abs(p[:6, 1]).max() < 1.2  # along the corridor first
    assert (gt.raw_paths[..., 0] < 9.5).all()  # nothing into the grass beyond the junction
    assert_valid_paths(m, planner, gt, pose)


def test_cross_junction_has_three_paths(make_scene):
    m, planner, gt = plan(make_scene, CROSS)
    assert gt.paths.shape == (3, 16, 2)
    ends = gt.paths[:, -1]
    assert ends[0, 1] < -6 and ends[2, 1] > 6
    np.testing.assert_allclose(ends[1], [15.0, 0.0], atol=0.4)
    assert_valid_paths(m, planner, gt, (0.0, 0.0, 0.0))


def test_wall_ahead_gives_no_paths(make_scene):
    _, _, gt = plan(make_scene, [(-3, 3, -3, 3, S), (3, 35, -35, 35, BLD)])
    assert not gt.reachable
    assert gt.paths.shape == (0, 16, 2) and gt.raw_paths.shape == (0, 16, 2)
    assert gt.targets.shape == (0, 2)
    m = make_scene(STRAIGHT)
    assert (
        not GroundTruthPlanner(m, TaskSpec()).plan(np.array([500.0, 0.0, 0.0])).reachable
    )  # off the map


def test_targets_in_open_plaza_span_the_field_of_view(make_scene):
    m, planner, gt = plan(make_scene, [(-35, 35, -35, 35, S)])
    ang = np.degrees(np.arctan2(gt.targets[:, 1], gt.targets[:, 0]))
    r = np.linalg.norm(gt.targets, axis=1)
    assert len(gt.targets) == 61  # one per 2-degree bin
    assert np.all(np.abs(ang) <= 60.0 + 1e-4) and ang.min() < -58 and ang.max() > 58
    assert np.all(np.diff(ang) > 0)
    assert np.all((r >= 15.0 - 1e-4) & (r <= 16.0 + 0.15))
    np.testing.assert_allclose(np.linalg.norm(gt.raw_paths[:, -1], axis=1), 15.0, atol=0.1)
    assert 3 <= len(gt.paths) < 20
    d = pairwise_hausdorff(gt.raw_paths, gt.raw_paths)
    assert (d[:, gt.selected].min(axis=1) <= planner.cfg.merge_threshold).all()  # a covering set
    assert_valid_paths(m, planner, gt, (0.0, 0.0, 0.0))


def test_road_is_never_crossed_but_a_crosswalk_is(make_scene):
    road = [*STRAIGHT, (8, 12, -35, 35, ROAD)]
    _, _, gt = plan(make_scene, road)
    assert not gt.reachable  # the walkway continues beyond the road, but only across it
    _, _, gt = plan(make_scene, [*road, (-35, 8, -35, 35, BLD)], profile="offroad")
    assert not gt.reachable  # roads carry traffic for every profile

    detour = [
        *road,
        (6, 8, -1.5, 5.5, S),  # along the near kerb to the crosswalk
        (8, 12, 2.5, 5.5, CW),
        (12, 14, -1.5, 5.5, S),  # and back along the far kerb
    ]
    m, planner, gt = plan(make_scene, detour)
    assert gt.reachable
    classes = m.lookup(gt.raw_paths.reshape(-1, 2).astype(np.float64))
    assert not np.isin(classes, [int(ROAD)]).any()
    assert np.isin(m.lookup(gt.paths.reshape(-1, 2).astype(np.float64)), [int(CW)]).any()
    assert (gt.paths[..., 0].max(axis=1) > 12).all()  # every path gets across
    assert_valid_paths(m, planner, gt, (0.0, 0.0, 0.0))


def test_robot_close_to_the_edge_starts_from_the_nearest_free_cell(make_scene):
    m, planner, gt = plan(make_scene, STRAIGHT, at=(0.0, 1.35))  # 0.15 m from the grass
    assert gt.paths.shape == (1, 16, 2)
    xy = to_map_frame(gt.paths[0].astype(np.float64), np.array([0.0, 1.35, 0.0]))
    assert xy[-1, 0] > 14.5 and np.abs(xy[1:, 1]).max() < 1.2  # back to the free band at once
    _, _, gt = plan(make_scene, STRAIGHT, at=(0.0, 4.5))  # on the grass, 3 m away
    assert not gt.reachable


def test_detour_limit_drops_long_ways_round(make_scene):
    # The walkway 15 m ahead is only reachable by a ~65 m loop behind the robot (> 2 * 15 m).
    loop = [
        (-10, 2, -1.5, 1.5, S),
        (-10, -7, -1.5, 18, S),
        (-10, 16.5, 15, 18, S),
        (13.5, 16.5, -5, 18, S),
    ]
    _, _, gt = plan(make_scene, loop)
    assert not gt.reachable
    m, planner, gt = plan(make_scene, loop, max_detour=5.0, view_rule=False)
    assert gt.reachable
    assert (gt.raw_paths[:, 5, 0] < -3).all()  # the way round starts backwards
    assert_valid_paths(m, planner, gt, (0.0, 0.0, 0.0))
    # ... so the view rule drops every one of them: no turning around behind the robot.
    _, _, ruled = plan(make_scene, loop, max_detour=5.0)
    assert not ruled.reachable and ruled.dropped == len(gt.raw_paths) and ruled.changed


def test_config_validation_and_plain_data():
    with pytest.raises(ConfigError, match=r"crop_size.*task.horizon 15"):
        GroundTruthConfig(crop_size=20.0).check_task(TaskSpec())
    GroundTruthConfig(crop_size=20.0).check_task(TaskSpec(horizon=8.0))
    with pytest.raises(ConfigError, match="profile"):
        TaskSpec(profile="hovercraft")
    with pytest.raises(ConfigError, match="n_waypoints"):
        TaskSpec(n_waypoints=1)
    with pytest.raises(ConfigError, match="max_detour"):
        GroundTruthConfig(max_detour=0.5)
    with pytest.raises(ConfigError, match="unknown key"):  # the task's horizon now
        from_dict(GroundTruthConfig, {"distance": 10.0})
    cfg = from_dict(GroundTruthConfig, {"merge_threshold": 1.0})
    assert cfg.merge_threshold == 1.0 and cfg.crop_size == 60.0


def test_planning_resolution_must_be_a_multiple_of_the_map_resolution(make_scene):
    m = make_scene(STRAIGHT)
    with pytest.raises(ValueError, match="multiple"):
        GroundTruthPlanner(m, TaskSpec(), GroundTruthConfig(planning_resolution=0.25))
