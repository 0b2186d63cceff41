"""Paths checked against what the lidar sees: hand-worked geometry, a wall, an open street and
a real room."""

from pathlib import Path

import numpy as np
import pytest

from mtgnav.generators.perception import local_ground, scan_points
from mtgnav.planning import Planner, SafetyConfig
from mtgnav.planning.safety import (
    SafetyCheck,
    obstacle_share,
    path_clearance,
    truncate_paths,
    visible_obstacles,
)
from mtgnav.sensors.pointcloud import cloud_to_scan
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec, TaskSpec

SENSOR, TASK = SensorSpec(), TaskSpec()
XT16 = Path(__file__).parents[1] / "data/real_scans/hesai_xt16_1732848128093928016.pcd"
GENERATORS = ["mtg", "mtg1", "dlow", "cvae", "geometric", "library", "straight", "random"]
WALL_X = 4.0
WALL = (WALL_X, WALL_X + 0.3, -25.0, 25.0, 2.0)  # a wall across the view, 4 m ahead


def straight(length=15.0, n=16, heading=0.0):
    s = length * np.arange(1, n + 1) / n
    return np.stack([s * np.cos(heading), s * np.sin(heading)], axis=-1)[None]


def test_path_clearance_hand_worked():
    path = straight()  # (1, 16, 2) along x to 15 m
    clear, length, share = path_clearance(path, np.array([[4.0, 0.0]]), radius=0.3, step=0.05)
    assert length[0] == pytest.approx(15.0)
    assert clear[0] == pytest.approx(3.7, abs=0.05)  # contact at 4.0 - 0.3
    assert share[0] == pytest.approx(0.6 / 15.0, abs=0.01)  # in contact from 3.7 to 4.3
    clear, _, share = path_clearance(path, np.array([[4.0, 0.5]]), radius=0.3)
    assert clear[0] == pytest.approx(15.0) and share[0] == 0.0  # passes 0.5 m beside it
    clear, length, share = path_clearance(path, np.zeros((0, 2)), radius=0.3)
    assert clear[0] == length[0] == pytest.approx(15.0) and share[0] == 0


def test_truncate_paths_hand_worked():
    path = np.array([[[1.0, 0.0], [2.0, 0.0], [2.0, 1.0]]])
    out = truncate_paths(path, np.array([1.5]))
    np.testing.assert_allclose(out[0], [[1.0, 0.0], [1.5, 0.0], [1.5, 0.0]])
    out = truncate_paths(path, np.array([2.5]))
    np.testing.assert_allclose(out[0], [[1.0, 0.0], [2.0, 0.0], [2.0, 0.5]])
    np.testing.assert_allclose(truncate_paths(path, np.array([3.0]))[0], path[0])


def test_what_counts_as_a_visible_obstacle():
    cfg = SafetyConfig()
    post = (8.0, 8.4, -0.2, 0.2, 1.0)  # a post: an obstacle
    curb = (2.0, 20.0, 3.0, 3.15, 0.12)  # a curb, lower than obstacle_height: not one
    canopy = (5.0, 12.0, -6.0, -2.0, 5.0, 2.5)  # tree crowns 2.5-5 m up: passable
    obs = box_observation([post, curb, canopy])
    xy = visible_obstacles(obs, SENSOR, cfg)
    assert len(xy) > 0
    assert np.all((xy[:, 0] >= 7.9) & (xy[:, 0] <= 8.5) & (np.abs(xy[:, 1]) <= 0.3))
    # Returns of the robot's own body (within ignore_within) are not obstacles.
    body = (0.3, 0.6, -0.3, 0.3, 1.0)
    assert len(visible_obstacles(box_observation([body]), SENSOR, cfg)) == 0


@pytest.fixture(scope="module")
def wall_obs():
    return box_observation([WALL], v=0.5, w=0.1)


@pytest.mark.parametrize("name", GENERATORS)
def test_wall_ahead_leaves_no_path_reported_clear_past_it(wall_obs, name):
    plan = Planner(name).plan(wall_obs, goal=(10.0, 0.0))
    clear_part = truncate_paths(plan.raw_trajectories, plan.clear_length)
    # Up to its clear length no path comes within the robot's radius of the wall's face.
    assert np.all(clear_part[..., 0] <= WALL_X - TASK.robot_radius + 0.05)
    crosses = (plan.raw_trajectories[..., 0] > WALL_X).any(axis=1)
    assert np.all(plan.blocked[crosses])
    if plan.chosen is not None:
        assert not crosses[plan.chosen]
    assert np.all(np.isfinite(plan.trajectories)) and np.all(np.isfinite(plan.clear_length))


@pytest.mark.parametrize("name", ["mtg", "geometric", "library", "straight"])
def test_open_street_keeps_every_path_clear(name):
    street = [
        (-10.0, 30.0, 3.5, 3.65, 0.12),  # curbs on both sides: lower than an obstacle
        (-10.0, 30.0, -3.65, -3.5, 0.12),
        (4.0, 14.0, -3.0, 3.0, 6.0, 3.0),  # tree crowns over the street, 3-6 m up
    ]
    plan = Planner(name).plan(box_observation(street), goal=(15.0, 0.0))
    assert not plan.blocked.any()
    np.testing.assert_allclose(plan.clear_length, plan.path_length)
    assert plan.status == "ok"


@pytest.mark.parametrize("name", ["mtg", "geometric", "straight"])
def test_real_room_scan_leaves_no_path_reported_clear_through_its_walls(name):
    planner = Planner(name)
    plan = planner.plan_clouds([XT16])
    # The walls, independently of the safety check: in each 2-degree sector, the farthest
    # return at wall height (0.3-1.5 m above the floor) from 1 m (as the check, taking nearer
    # returns for the robot's own body or its carrier) to 20 m.
    pts = cloud_to_scan(XT16, SENSOR).scan.points()[:, :3]
    floor = -0.9
    wall = pts[(pts[:, 2] > floor + 0.3) & (pts[:, 2] < floor + 1.5)]
    d = np.hypot(wall[:, 0], wall[:, 1])
    near = (d > SafetyConfig().ignore_within) & (d < 20)  # closer returns are the robot itself
    wall, d = wall[near], d[near]
    sector = np.floor(np.degrees(np.arctan2(wall[:, 1], wall[:, 0])) / 2).astype(int) + 90
    farthest = np.zeros(180)
    np.maximum.at(farthest, sector, d)
    farthest[farthest == 0] = np.inf  # no wall seen in that sector
    clear_part = truncate_paths(plan.raw_trajectories, plan.clear_length)
    for k in range(len(clear_part)):
        dense = np.linspace(0, 1, 200)[:, None]
        seg = np.concatenate([np.zeros((1, 2)), clear_part[k]])
        p = np.concatenate([a + dense * (b - a) for a, b in zip(seg[:-1], seg[1:], strict=True)])
        s = np.floor(np.degrees(np.arctan2(p[:, 1], p[:, 0])) / 2).astype(int) + 90
        assert np.all(np.hypot(p[:, 0], p[:, 1]) < farthest[s] + 1e-6), f"path {k}"
    # No goal was given: the plan is no_clear_path exactly when every path is blocked. A 15 m
    # path straight ahead does not fit in the room; a generator may end paths inside it.
    assert plan.status == ("no_clear_path" if plan.blocked.all() else "no_goal")
    if name == "straight":
        assert plan.status == "no_clear_path"


def test_obstacle_share_is_the_colliding_share_of_path_length(wall_obs):
    paths = np.concatenate([straight(), straight(heading=np.pi / 2)])  # ahead; to the left
    share = obstacle_share(paths, wall_obs, SENSOR, TASK)
    # Ahead the path passes within 0.3 m of the wall's face (its back is hidden): 0.6 m of 30.
    assert share == pytest.approx(0.6 / 30.0, abs=0.005)
    open_share = obstacle_share(paths, box_observation([]), SENSOR, TASK)
    assert open_share == 0.0


@pytest.mark.parametrize("radius", [0.0, 0.05, 0.3, 1.5])
def test_path_clearance_equals_brute_force(radius):
    # Only obstacles near the paths reach the KD-tree; every distance is checked here instead.
    rng = np.random.default_rng(int(radius * 100))
    trajs = np.cumsum(rng.normal([0.9, 0.0], [0.2, 0.4], (5, 16, 2)), axis=1).astype(np.float32)
    obstacles = rng.uniform([-5.0, -15.0], [20.0, 15.0], (3000, 2))
    near = trajs.reshape(-1, 2)[rng.integers(0, 80, 200)]  # obstacles close to the paths too
    on_path = near + rng.normal(0, radius + 0.01, (200, 2))
    obstacles = np.concatenate([obstacles, on_path])
    clear, length, share = path_clearance(trajs, obstacles, radius, 0.05)
    p = np.concatenate([np.zeros((5, 1, 2)), trajs], axis=1).astype(np.float64)
    n = int(np.ceil(np.linalg.norm(np.diff(p, axis=1), axis=-1).max() / 0.05))  # pieces/segment
    for k in range(5):
        done, hit_length, first = 0.0, 0.0, None
        for a, b in zip(p[k, :-1], p[k, 1:], strict=True):
            seg = np.hypot(*(b - a)) / n
            for t in (np.arange(n) + 0.5) / n:
                d = np.hypot(*(obstacles - (a + t * (b - a))).T).min()
                if d < radius:
                    hit_length += seg
                    first = done if first is None else first
                done += seg
        np.testing.assert_allclose(length[k], done, rtol=1e-12)
        np.testing.assert_allclose(clear[k], done if first is None else first, rtol=1e-12)
        np.testing.assert_allclose(share[k], hit_length / done, rtol=1e-9)
    if radius > 0:
        assert (clear < length).any()


def _numpy_obstacles(obs, sensor, cfg):
    # The formulation the compiled check replaced, from the perception functions themselves.
    pcfg = cfg.perception()
    points = scan_points(obs, sensor, pcfg)
    lg = local_ground(points, pcfg, sensor.mount_height)
    dz = points[:, 2] - lg.ground.ravel()[lg.flat]
    tall = lg.inside & (dz > cfg.obstacle_height) & (dz < cfg.max_height)
    counts = np.bincount(lg.flat[tall], minlength=lg.ground.size)
    tall &= counts[lg.flat] >= cfg.min_points
    return points[np.flatnonzero(tall), :2]


@pytest.mark.parametrize(
    "boxes, v, w",
    [
        ([WALL], 0.5, 0.0),
        ([(3.0, 4.0, -1.0, 1.0, 0.4), (5.0, 9.0, 2.0, 3.0, 3.0, 2.0)], 1.0, 0.3),  # low, canopy
        ([(x, x + 0.2, -2.0, -1.8, 1.0) for x in np.arange(1.0, 20.0, 0.7)], 1.2, -0.2),
    ],
)
def test_compiled_obstacles_equal_the_perception_formulation(boxes, v, w):
    obs = box_observation(boxes, v=v, w=w)
    rng = np.random.default_rng(0)  # noise and dropped returns: uneven ground, varied cells
    obs.ranges[:] = np.where(rng.random(obs.ranges.shape) < 0.1, 0.0, obs.ranges)
    obs.ranges[:] = np.where(obs.ranges > 0, obs.ranges + rng.normal(0, 0.02, obs.ranges.shape), 0)
    for cfg in (SafetyConfig(), SafetyConfig(min_points=1, resolution=0.3, ground_window=1.5)):
        check = SafetyCheck(SENSOR, cfg)
        for _ in range(2):  # the buffers are clean again after a call
            np.testing.assert_array_equal(check.obstacles(obs), _numpy_obstacles(obs, SENSOR, cfg))
        np.testing.assert_array_equal(visible_obstacles(obs, SENSOR, cfg), check.obstacles(obs))


def test_planner_check_is_path_clearance(wall_obs):
    check = SafetyCheck(SENSOR)
    obstacles = check.obstacles(wall_obs)
    trajs = Planner("geometric").plan(wall_obs).raw_trajectories
    clear, length = check.clearance(trajs, TASK.robot_radius)
    expected = path_clearance(trajs, obstacles, TASK.robot_radius, SafetyConfig().step)
    np.testing.assert_array_equal(clear, expected[0])
    np.testing.assert_array_equal(length, expected[1])
    assert (clear < length).any()
