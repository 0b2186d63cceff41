"""`bag plan` and `data from-bag` on a bag with clouds but no odometry: refused naming
``--odom-source lidar``, which plans (builds) with velocities estimated from the clouds and
says so in every plan (the manifest)."""

import json

import pytest

from mtgnav.bags import BagReader
from mtgnav.cli import main
from mtgnav.planning.replay import LIDAR_ODOMETRY_WARNING
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus


def error_line(capsys) -> str:
    """The command's one stderr line, ``mtgnav: error: ...`` (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert err.startswith("mtgnav: error: ") and "\n" not in err, err
    return err


@pytest.fixture(scope="module")
def lidar_only(tmp_path_factory):
    """A ROS 1 bag of 12 clouds at 3 Hz and no odometry topic."""
    path = tmp_path_factory.mktemp("lidar_only") / "drive.bag"
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    cfg = RecordConfig(format="ros1", odom_topic=None)
    record_bag(world, path, 12, 1, sensor=SensorSpec(azimuth_resolution_deg=1.0), cfg=cfg)
    return path


def _plan(bag, out, *odom):
    argv = ["bag", "plan", str(bag), "--cloud-topic", "/velodyne_points", *odom]
    return main([*argv, "--generator", "straight", "--out", str(out)])


def test_without_odometry_the_error_names_the_lidar_option(lidar_only, tmp_path, capsys):
    assert _plan(lidar_only, tmp_path / "o.bag", "--odom-topic", "/odom") == 2
    line = error_line(capsys)
    assert "--odom-topic '/odom' is not in the bag" in line and "--odom-source lidar" in line
    assert _plan(lidar_only, tmp_path / "o.bag") == 2
    assert "--odom-topic is required" in error_line(capsys)
    assert not (tmp_path / "o.bag").exists()


def test_bag_plan_with_lidar_odometry_flags_every_plan(lidar_only, tmp_path, capsys):
    out = tmp_path / "o.bag"
    assert _plan(lidar_only, out, "--odom-source", "lidar") == 0
    with BagReader(out) as bag:
        plans = [json.loads(msg.data) for _, msg, _ in bag.messages("/mtgnav/plan")]
    assert len(plans) >= 8  # of 12 clouds: the first ones fill the history
    assert all(LIDAR_ODOMETRY_WARNING in p["warnings"] for p in plans)


def test_lidar_and_an_odometry_topic_exclude_each_other(lidar_only, tmp_path, capsys):
    both = ["--odom-topic", "/o", "--odom-source", "lidar"]
    assert _plan(lidar_only, tmp_path / "o.bag", *both) == 2
    assert "exclude each other" in error_line(capsys)
