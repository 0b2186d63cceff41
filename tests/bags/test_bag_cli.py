"""`mtgnav bag info`, `mtgnav bag plan` (with `--live`: served to Foxglove as it plans) and
`mtgnav data from-bag` from the command line."""

import socket

import pytest

from mtgnav.bags import BagReader
from mtgnav.cli import main
from mtgnav.data.format import read_manifest
from mtgnav.planning import Planner
from mtgnav.planning.foxglove import BagLiveView
from mtgnav.planning.replay import ReplayConfig, replay_bag
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.io import save_semantic_map


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("bag_cli")
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 5)
    save_semantic_map(world, root / "map.yaml")
    cfg = RecordConfig(format="ros1", pose_type="geometry_msgs/msg/PoseWithCovarianceStamped")
    record_bag(world, root / "drive.bag", 45, 0, sensor=SensorSpec(), cfg=cfg)  # 15 s at 3 Hz
    return root


def test_bag_info_lists_topics(recorded, capsys):
    assert main(["bag", "info", str(recorded / "drive.bag")]) == 0
    out = capsys.readouterr().out
    assert "ros1" in out and "/velodyne_points  sensor_msgs/msg/PointCloud2  45" in out


def test_bag_plan_writes_a_ros2_bag_from_a_ros1_bag(recorded, tmp_path, capsys):
    out = tmp_path / "plans"
    args = ["bag", "plan", str(recorded / "drive.bag"), "--cloud-topic", "/velodyne_points"]
    args += ["--odom-topic", "/odom", "--out", str(out), "--generator", "library"]
    args += ["--format", "ros2-mcap", "--goal", "10,2"]
    assert main(args) == 0
    assert "43 plans from 45 clouds" in capsys.readouterr().out
    with BagReader(out) as bag:
        assert bag.format == "ros2-mcap"
        assert bag.topics["/mtgnav/path"].count == 43
        assert bag.topics["/mtgnav/trajectories"].count == 43


def test_bag_plan_names_a_missing_topic_in_one_line(recorded, tmp_path, capsys):
    args = ["bag", "plan", str(recorded / "drive.bag"), "--cloud-topic", "/points"]
    args += ["--odom-topic", "/odom", "--out", str(tmp_path / "o.bag"), "--generator", "straight"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--cloud-topic '/points' is not in the bag" in err


def test_data_from_bag_builds_a_dataset(recorded, tmp_path, capsys):
    out = tmp_path / "ds"
    args = ["data", "from-bag", str(recorded / "drive.bag"), "--cloud-topic", "/velodyne_points"]
    args += ["--odom-topic", "/odom", "--pose-topic", "/robot_pose", "--map"]
    args += [str(recorded / "map.yaml"), "--block-seconds", "4", "--gap-seconds", "1"]
    args += ["--out", str(out), "--set", "sample_stride=3"]
    assert main(args) == 0
    man = read_manifest(out)
    assert man["settings"]["source"]["kind"] == "bag"
    assert man["counts"]["samples"] > 0 and len(man["splits"]["train"]) >= 1
    assert "time blocks" in capsys.readouterr().out


def test_bag_plan_live_serves_each_cloud_and_plan_and_frees_the_port(recorded, tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["bag", "plan", str(recorded / "drive.bag"), "--cloud-topic", "/velodyne_points"]
    args += ["--odom-topic", "/odom", "--out", str(tmp_path / "plans.bag")]
    args += ["--generator", "straight", "--live", str(port)]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert f"serving the replay live on ws://127.0.0.1:{port}" in captured.err
    assert "43 plans from 45 clouds" in captured.out
    with pytest.raises(OSError):  # the server stopped with the replay
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    # what it served: every cloud and every plan, on the Foxglove schemas
    planner = Planner("straight")
    cfg = ReplayConfig(cloud_topic="/velodyne_points", odom_topic="/odom")
    with BagLiveView(0) as view:
        summary = replay_bag(
            recorded / "drive.bag", tmp_path / "again.bag", planner, cfg, live=view
        )
    assert summary.clouds == 45 and summary.bad_clouds == 0 and summary.plans == 43
    assert view.out.counts == {"/lidar": 45, "/paths": 43, "/plan": 43}
