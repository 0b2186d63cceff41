"""The simulated robot: stays on walkways, keeps its rates and limits, deterministic per seed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.simulation.drive import RobotConfig, drive
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world import Cls, MapError, SemanticMap

WALKABLE = [int(Cls.SIDEWALK), int(Cls.CROSSWALK)]
SENSOR, TASK = SensorSpec(), TaskSpec()


@pytest.fixture(scope="module")
def long_drive(campus):
    return drive(campus, RobotConfig(goal_distance=(20.0, 50.0)), SENSOR, TASK, 240, seed=3)


def test_stays_on_walkways_and_never_on_the_road(campus, long_drive):
    classes = campus.lookup(long_drive.poses[:, :2])
    assert np.isin(classes, WALKABLE).mean() >= 0.99
    assert not (classes == int(Cls.ROAD)).any()
    xy = long_drive.poses[:, :2]
    assert np.hypot(*np.ptp(xy, axis=0)) > 25  # it really goes places


def test_timing_follows_the_sensor_periods(long_drive):
    d, cfg = long_drive, RobotConfig()
    assert len(d.lidar_t) == len(d.lidar_poses) == 240
    np.testing.assert_allclose(np.diff(d.t), 1 / cfg.sim_rate)
    np.testing.assert_allclose(np.diff(d.odom_t), SENSOR.velocity_period)
    np.testing.assert_allclose(np.diff(d.lidar_t), SENSOR.scan_period)
    assert d.lidar_t[0] >= 1.0 - 1e-9 and d.t[0] == 0.0
    assert abs(len(d.odom_t) - d.t[-1] / SENSOR.velocity_period) <= 1.5
    assert (np.searchsorted(d.odom_t, d.lidar_t, side="right") >= 10).all()
    assert d.poses.shape == (len(d.t), 3) and d.odom.shape == (len(d.odom_t), 2)
    np.testing.assert_array_equal(d.lidar_poses, d.poses[np.searchsorted(d.t, d.lidar_t)])
    assert d.t[-1] == d.lidar_t[-1]


def test_speed_and_turn_limits(campus):
    cfg = RobotConfig(goal_distance=(20.0, 50.0), stop_rate=0.0)
    d = drive(campus, cfg, SENSOR, TASK, 240, seed=4)
    v, w = d.odom.T
    assert cfg.speed_range[0] <= v.mean() <= cfg.speed_range[1]
    assert v.max() < cfg.speed_range[1] + 0.15 and v.min() > -0.1
    yaw_rate = np.angle(np.exp(1j * np.diff(d.poses[:, 2]))) * cfg.sim_rate
    assert np.abs(yaw_rate).max() < cfg.max_yaw_rate + 0.15
    slow = RobotConfig(goal_distance=(20.0, 50.0), stop_rate=0.0, speed_range=(0.5, 0.8))
    assert 0.5 <= drive(campus, slow, SENSOR, TASK, 240, seed=4).odom[:, 0].mean() <= 0.8


def test_random_stops(campus):
    cfg = RobotConfig(goal_distance=(20.0, 50.0), stop_rate=0.3, stop_duration=(2.0, 3.0))
    d = drive(campus, cfg, SENSOR, TASK, 240, seed=5)
    speed = np.linalg.norm(np.diff(d.poses[:, :2], axis=0), axis=1) * cfg.sim_rate
    still = np.convolve(speed < 0.05, np.ones(30), "valid") == 30  # a full second at rest
    assert still.any()


def test_noise_free_odometry_matches_the_motion(campus):
    cfg = RobotConfig(goal_distance=(20.0, 50.0), odom_noise=(0.0, 0.0), process_noise=(0.0, 0.0))
    d = drive(campus, cfg, SENSOR, TASK, 60, seed=6)
    k = np.searchsorted(d.t, d.odom_t)[:-1]
    step = d.poses[k + 1] - d.poses[k]
    dt = 1 / cfg.sim_rate
    np.testing.assert_allclose(np.hypot(step[:, 0], step[:, 1]) / dt, d.odom[:-1, 0], atol=1e-9)
    dyaw = np.angle(np.exp(1j * step[:, 2])) / dt
    np.testing.assert_allclose(dyaw, d.odom[:-1, 1], atol=1e-9)
    noisy = drive(campus, RobotConfig(goal_distance=(20.0, 50.0)), SENSOR, TASK, 60, seed=6)
    assert not np.array_equal(noisy.odom, d.odom)


def test_deterministic_per_seed(campus):
    cfg = RobotConfig(goal_distance=(20.0, 50.0))
    a, b, c = (drive(campus, cfg, SENSOR, TASK, 30, seed=s) for s in (11, 11, 12))
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
    assert not np.array_equal(a.poses, c.poses)


def test_unusable_maps_raise_map_error():
    grass = SemanticMap(np.full((100, 100), int(Cls.GRASS), np.uint8), 0.1)
    with pytest.raises(MapError, match="no traversable"):
        drive(grass, RobotConfig(), SENSOR, TASK, 10, seed=0)
    thin = np.full((100, 100), int(Cls.GRASS), np.uint8)
    thin[50:54, :] = Cls.SIDEWALK  # 0.4 m wide: narrower than the robot
    with pytest.raises(MapError, match="robot_radius"):
        drive(SemanticMap(thin, 0.1), RobotConfig(), SENSOR, TASK, 10, seed=0)


def test_config_validation():
    assert from_dict(RobotConfig, to_dict(RobotConfig())) == RobotConfig()
    assert from_dict(RobotConfig, {"speed_range": [0.5, 1.0]}).speed_range == (0.5, 1.0)
    with pytest.raises(ConfigError, match="sensor.velocity_period"):
        RobotConfig().check_sensor(SensorSpec(velocity_period=1 / 7))
    with pytest.raises(ConfigError, match="first_lidar_time"):
        RobotConfig(first_lidar_time=0.5).check_sensor(SENSOR)
    with pytest.raises(ConfigError, match="speed_range"):
        RobotConfig(speed_range=(2.0, 1.0))
    with pytest.raises(ConfigError, match="unknown key"):  # the task's now
        from_dict(RobotConfig, {"profile": "sidewalk"})
    with pytest.raises(ValueError, match="n_lidar_frames"):
        drive(SemanticMap(np.ones((10, 10), np.uint8)), RobotConfig(), SENSOR, TASK, 0, seed=0)


def test_a_4_hz_lidar_is_stamped_every_quarter_second(campus):
    sensor = SensorSpec(scan_period=0.25)
    d = drive(campus, RobotConfig(sim_rate=40.0), sensor, TASK, 20, seed=2)
    np.testing.assert_allclose(np.diff(d.lidar_t), 0.25)
    np.testing.assert_allclose(np.diff(d.odom_t), 0.1)
