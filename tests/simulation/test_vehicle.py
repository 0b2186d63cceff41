"""The shared vehicle: the unicycle keeps its limits, and the follower keeps the robot's disc
on the path (turn in place first, then track within a few centimetres, corners included), so
that a path clearing walls by 0.35 m is driven by a 0.3 m robot without contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.navigation.loop import NavConfig
from mtgnav.navigation.robot import MotionConfig
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.vehicle import (
    DATA_FOLLOWER,
    Pursuit,
    VehicleConfig,
    arc_length,
    path_corners,
    point_at,
    pursuit_command,
    step,
)

DT = 1.0 / 30.0
QUIET = VehicleConfig(process_noise=(0.0, 0.0), odom_noise=(0.0, 0.0))
NOISY = VehicleConfig(process_noise=(0.1, 0.1))  # five times the default execution noise
RADIUS = 0.3  # the task's robot radius [m]


def dense(corners, spacing: float = 0.25) -> np.ndarray:
    """A polyline (P, 2) through ``corners``, points ``spacing`` m apart (as planners give)."""
    pts = np.asarray(corners, dtype=np.float64)
    s = arc_length(pts)
    return point_at(pts, s, np.linspace(0.0, s[-1], int(np.ceil(s[-1] / spacing)) + 1))


STRAIGHT = dense([[0, 0], [10, 0]])
L_SHAPE = dense([[0, 0], [4, 0], [4, 5]])
_x = np.linspace(0.0, 12.0, 241)
S_SHAPE = np.stack([_x, np.sin(_x / 1.5)], axis=-1)  # radius of curvature down to 2.25 m


def drive(path, start, cfg=QUIET, seed=0, seconds=40.0):
    """States (N, 5) of the robot following ``path`` from ``start`` = (x, y, yaw) at rest,
    with the process noise of ``cfg`` drawn from ``seed``; ends once at rest at the end."""
    rng = np.random.default_rng(seed)
    pursuit, state = Pursuit.along(path), np.array([*start, 0.0, 0.0])
    states = [state]
    for _ in range(round(seconds / DT)):
        v, w, _ = pursuit_command(pursuit, state, cfg)
        state, _, _ = step(state, v, w, cfg, DT, rng.standard_normal(2) * cfg.process_noise)
        states.append(state)
        if pursuit.remaining < 0.3 and v == 0.0 and w == 0.0 and abs(state[3]) < 1e-9:
            break
    return np.array(states)


def cross_track(path: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Distance (N,) [m] of points ``xy`` (N, 2) from ``path`` (P, 2) extended by a metre at
    each end (a stop a little short of or past its end is not a cross-track error)."""
    head = path[0] - (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    tail = path[-1] + (path[-1] - path[-2]) / np.linalg.norm(path[-1] - path[-2])
    return off_path(np.vstack([head, path, tail]), xy)


def off_path(path: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Distance (N,) [m] of points ``xy`` (N, 2) from the polyline ``path`` (P, 2)."""
    a, e = path[:-1], np.diff(path, axis=0)
    t = np.clip(((xy[:, None] - a[None]) * e[None]).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    return np.linalg.norm(xy[:, None] - (a[None] + t[..., None] * e[None]), axis=-1).min(axis=1)


def wall_distance(xy: np.ndarray, walls: list[np.ndarray]) -> float:
    """Smallest distance [m] from points ``xy`` (N, 2) to the wall polylines."""
    return min(off_path(w, xy).min() for w in walls)


def corridor(path_corners_, half_width: float) -> list[np.ndarray]:
    """The two walls of the corridor (0, 0) -> (4, 0) -> (4, 5) ``half_width`` m either side."""
    h = half_width
    assert np.allclose(path_corners_, [[0, 0], [4, 0], [4, 5]])
    return [
        np.array([[-1.0, h], [4 - h, h], [4 - h, 6.0]]),
        np.array([[-1.0, -h], [4 + h, -h], [4 + h, 6.0]]),
    ]


# --- the unicycle ---------------------------------------------------------------------------


def test_a_tick_changes_speed_and_yaw_rate_by_at_most_the_acceleration_limits():
    state, v, w = step(np.zeros(5), 10.0, -10.0, QUIET, DT, np.zeros(2))
    assert v == pytest.approx(QUIET.max_accel * DT)
    assert w == pytest.approx(-QUIET.max_yaw_accel * DT)
    for _ in range(300):
        state, v, w = step(state, 10.0, -10.0, QUIET, DT, np.zeros(2))
    assert (v, w) == pytest.approx((QUIET.max_speed, -QUIET.max_yaw_rate))


def test_process_noise_moves_a_robot_at_rest_only_with_noise_at_rest():
    for cfg, creeps in ((VehicleConfig(), False), (VehicleConfig(noise_at_rest=True), True)):
        state, v, w = step(np.zeros(5), 0.0, 0.0, cfg, DT, np.array([0.3, -0.3]))
        assert ((v, w) != (0.0, 0.0)) == creeps
        assert bool(np.any(state[:3] != 0.0)) == creeps


# --- the follower ---------------------------------------------------------------------------


@pytest.mark.parametrize("cfg", [QUIET, NOISY], ids=["quiet", "noisy"])
@pytest.mark.parametrize(
    ("path", "bound"),
    [(STRAIGHT, 0.01), (L_SHAPE, 0.03), (S_SHAPE, 0.05)],
    ids=["straight", "L", "S"],
)
def test_the_follower_keeps_within_a_few_centimetres_of_the_path(path, bound, cfg):
    heading = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
    for seed in range(3):
        states = drive(path, (*path[0], heading), cfg, seed)
        assert cross_track(path, states[:, :2]).max() < bound
        assert np.hypot(*(states[-1, :2] - path[-1])) < 0.05  # stopped on the end
        assert states[:, 3].max() > 1.0  # at speed on the way, not crawling


def test_a_robot_10_cm_beside_the_path_joins_it_within_a_metre_and_overshoots_little():
    states = drive(STRAIGHT, (0.0, 0.1, 0.0))
    assert states[:, 1].min() > -0.03  # a small swing to the other side
    assert np.abs(states[states[:, 0] > 1.0, 1]).max() < 0.03
    assert np.abs(states[states[:, 0] > 3.0, 1]).max() < 0.005


def test_a_path_behind_the_robot_is_driven_after_turning_in_place():
    states = drive(STRAIGHT, (0.0, 0.0, 0.9 * math.pi))
    moved = np.flatnonzero(np.hypot(states[:, 0], states[:, 1]) > 1e-9)[0]
    assert moved > 30  # it turned on the spot first (more than a second) ...
    assert abs(math.remainder(states[moved, 2], 2 * math.pi)) < math.radians(5.0)  # to face it
    assert cross_track(STRAIGHT, states[:, :2]).max() < 0.01  # ... then tracked it


def test_the_robot_stops_on_a_corner_and_turns_there_instead_of_cutting_it():
    states = drive(L_SHAPE, (0.0, 0.0, 0.0))
    at_corner = np.hypot(states[:, 0] - 4.0, states[:, 1]) < 0.03
    assert at_corner.any() and states[at_corner, 3].min() < 0.05
    pursuit = Pursuit.along(L_SHAPE)
    pursuit.prepare(QUIET)
    assert pursuit.corners == pytest.approx([4.0])
    assert len(path_corners(S_SHAPE, arc_length(S_SHAPE), 0.5, 30.0)) == 0  # smooth: none
    mild = dense([[0, 0], [4, 0], [8, 2]])  # a 27-degree bend: slowed for, no stop
    assert len(path_corners(mild, arc_length(mild), 0.5, QUIET.corner_deg)) == 0


@pytest.mark.parametrize("yaw", [0.0, 0.5 * math.pi, math.pi, -2.5])
@pytest.mark.parametrize("half_width", [RADIUS + 0.05, RADIUS + 0.35])
def test_an_l_shaped_corridor_is_driven_without_contact(yaw, half_width):
    """The path runs down the corridor's middle: clearance ``half_width`` to both walls (the
    robot's radius plus 5 or 35 cm); the robot starts facing ``yaw`` at its start."""
    walls = corridor([[0, 0], [4, 0], [4, 5]], half_width)
    for cfg, seed in ((QUIET, 0), (VehicleConfig(), 1), (NOISY, 2), (NOISY, 3)):
        states = drive(L_SHAPE, (0.0, 0.0, yaw), cfg, seed)
        assert wall_distance(states[:, :2], walls) > RADIUS
        assert np.hypot(*(states[-1, :2] - L_SHAPE[-1])) < 0.05


def test_a_path_along_a_wall_just_after_a_turn_in_place():
    """A path 0.35 m from a wall on its left, the robot facing the wall at its start (the
    closed loop's case after a goal-behind or recovery turn): no contact."""
    wall = [np.array([[-2.0, 0.35], [12.0, 0.35]])]
    for yaw in (0.5 * math.pi, -0.6 * math.pi, math.pi):
        for seed in range(3):
            states = drive(STRAIGHT, (0.0, 0.0, yaw), NOISY, seed)
            assert wall_distance(states[:, :2], wall) > RADIUS


# --- the configuration ------------------------------------------------------------------------


def test_vehicle_config_loads_from_yaml_data_and_refuses_impossible_values():
    assert from_dict(VehicleConfig, to_dict(VehicleConfig())) == VehicleConfig()
    assert from_dict(VehicleConfig, {"process_noise": [0.1, 0.0]}).process_noise == (0.1, 0.0)
    with pytest.raises(ConfigError, match="VehicleConfig.max_speed"):
        VehicleConfig(max_speed=0.0)
    with pytest.raises(ConfigError, match="min_lookahead"):
        VehicleConfig(min_lookahead=2.0, lookahead=1.0)
    with pytest.raises(ConfigError, match="align_deg"):
        VehicleConfig(align_deg=40.0, turn_in_place_deg=30.0)
    with pytest.raises(ConfigError, match="corner_deg"):
        VehicleConfig(corner_deg=0.0)


def test_the_closed_loop_motion_config_is_the_vehicle_and_keeps_its_old_keys():
    assert MotionConfig is VehicleConfig
    old = {"max_speed": 1.2, "lookahead": 1.5, "min_lookahead": 0.5, "lookahead_time": 1.0}
    old |= {"turn_in_place_deg": 60.0, "process_noise": [0.0, 0.0]}
    nav = from_dict(NavConfig, {"motion": old})
    assert isinstance(nav.motion, VehicleConfig) and nav.motion.max_speed == 1.2
    with pytest.raises(ConfigError, match="unknown key"):
        from_dict(NavConfig, {"motion": {"lookahed": 1.0}})


def test_the_data_drive_reads_its_vehicle_from_its_own_keys():
    robot = RobotConfig(max_accel=0.8, max_yaw_rate=0.9, lookahead=2.5, speed_range=(0.5, 1.7))
    v = robot.vehicle
    assert (v.max_speed, v.max_accel, v.max_yaw_rate) == (1.7, 0.8, 0.9)
    assert (v.lookahead, v.min_lookahead, v.turn_chord) == (2.5, 2.5, 2.5)
    assert (v.process_noise, v.odom_noise) == (robot.process_noise, robot.odom_noise)
    assert all(getattr(v, k) == value for k, value in DATA_FOLLOWER.items())
