"""Lidar odometry: velocities from consecutive clouds of a simulated drive match the robot's true
motion, and clouds that cannot be registered give gaps, not numbers."""

import numpy as np
import pytest

from mtgnav.bags import BagReader
from mtgnav.sensors.odometry import (
    LidarOdometryConfig,
    lidar_velocities,
    planar_points,
)
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus

SENSOR = SensorSpec(azimuth_resolution_deg=1.0, scan_period=0.1)


@pytest.fixture(scope="module")
def lidar_only_bag(tmp_path_factory):
    """A 10 Hz drive of 4 s through a campus, recorded without an odometry topic."""
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    path = tmp_path_factory.mktemp("lidar") / "drive_mcap"
    cfg = RecordConfig(format="ros2-mcap", odom_topic=None)
    rec = record_bag(world, path, 40, 1, sensor=SENSOR, robot=RobotConfig(sim_rate=50.0), cfg=cfg)
    return path, rec


def test_velocities_from_the_clouds_match_the_true_motion(lidar_only_bag):
    path, rec = lidar_only_bag
    with BagReader(path) as bag:
        assert "/odom" not in bag.topics
        odom = bag.lidar_odometry("/velodyne_points", SENSOR.mount_height)
    assert len(odom.stamp_ns) >= 35  # of 39 pairs
    assert np.all(np.diff(odom.stamp_ns) > 0) and np.isfinite(odom.values).all()
    truth = rec.lidar_velocities(odom.stamp_ns)
    assert truth[:, 0].max() > 1.0  # the robot drives: standing still would not test much
    err = np.abs(odom.values - truth)
    assert err[:, 0].mean() < 0.15 and err[:, 1].mean() < 0.05, err.mean(axis=0)


def test_only_vertical_structure_is_registered():
    """The ground and a canopy's underside move with the lidar; walls stay."""
    cfg = LidarOdometryConfig()
    ground = np.column_stack([np.linspace(1, 20, 200), np.zeros(200), np.full(200, -0.7)])
    canopy = np.column_stack([np.zeros(50), np.linspace(2, 8, 50), np.full(50, 1.5)])
    wall = np.array([[10.0, y, z] for y in np.arange(-3, 3, 0.25) for z in (-0.2, 0.4, 1.0)])
    pts = planar_points(np.concatenate([ground, canopy, wall]), 0.73, cfg)
    assert len(pts) == 24 and np.allclose(pts[:, 0], 10.0)


def test_clouds_without_structure_give_no_readings():
    rng = np.random.default_rng(0)
    flat = [(k * 100_000_000, rng.uniform(-20, 20, (500, 3)) * (1, 1, 0) - (0, 0, 0.7))
            for k in range(5)]  # fmt: skip
    stamps, values = lidar_velocities(flat, 0.73)
    assert stamps.shape == (0,) and values.shape == (0, 2)
