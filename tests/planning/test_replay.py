"""Replaying a bag through a planner: every plan comes back as a bag to view, at the lidar's
stamps and in its frame, in ROS 1 and ROS 2 (sqlite3, MCAP)."""

import json

import numpy as np
import pytest

from mtgnav.bags import BagError, BagReader, marker_paths
from mtgnav.config import ConfigError
from mtgnav.planning import Planner
from mtgnav.planning.replay import ReplayConfig, replay_bag
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus

COARSE = SensorSpec(azimuth_resolution_deg=1.0)


@pytest.fixture(scope="module")
def world():
    return generate_campus(CampusConfig(size_m=(80.0, 80.0)), 3)


def _outputs(path):
    """{topic: [(bag time, message)]} of a bag."""
    got = {}
    with BagReader(path) as bag:
        for topic, t, msg, _ in bag.stream(list(bag.topics)):
            got.setdefault(topic, []).append((t, msg))
    return got


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_ros1_replay_writes_path_markers_and_plan_in_the_lidar_frame_and_stamps(world, tmp_path):
    rec_cfg = RecordConfig(format="ros1", cloud_topic="/os/points", lidar_frame="os_sensor")
    rec = record_bag(world, tmp_path / "in.bag", 9, 0, sensor=COARSE, cfg=rec_cfg)
    cfg = ReplayConfig(cloud_topic="/os/points", odom_topic="/odom")
    s = replay_bag(
        tmp_path / "in.bag", tmp_path / "out.bag", Planner("library", sensor=COARSE), cfg
    )
    assert s.format == "ros1" and s.clouds == 9
    assert s.waiting == 2 and s.plans == 7  # the model needs 3 scans: plans from the 3rd on
    assert s.statuses["ok"] > 0  # straight ahead is open somewhere on the drive
    got = _outputs(tmp_path / "out.bag")
    assert sorted(got) == ["/mtgnav/path", "/mtgnav/plan", "/mtgnav/trajectories", "/os/points"]
    clouds = [_stamp(m) for _, m in got["/os/points"]]
    assert clouds == rec.cloud_stamp_ns.tolist()  # copied clouds keep their stamps exactly
    paths = got["/mtgnav/path"]
    assert [_stamp(m) for _, m in paths] == clouds[2:]
    for (t_path, path), (t_mk, markers), (_, plan) in zip(
        paths, got["/mtgnav/trajectories"], got["/mtgnav/plan"], strict=True
    ):
        assert path.header.frame_id == "os_sensor" and t_path == t_mk
        assert {m.header.frame_id for m in markers.markers} == {"os_sensor"}
        info = json.loads(plan.data)
        lines = marker_paths(markers)
        assert len(lines) == len(info["paths"]) == 5
        for line, p in zip(lines, info["paths"], strict=True):
            np.testing.assert_allclose(line[1:, :2], p["waypoints"], atol=1e-3)
        xyz = np.array(
            [(q.pose.position.x, q.pose.position.y, q.pose.position.z) for q in path.poses]
        )
        if info["status"] == "ok":
            chosen = info["paths"][info["chosen"]]["waypoints"]
            np.testing.assert_allclose(xyz[:, :2], chosen, atol=1e-3)
            np.testing.assert_allclose(xyz[:, 2], -COARSE.mount_height)  # on the ground
        else:
            assert len(path.poses) == 0  # no stale path left on screen


def test_ros2_mcap_with_the_shipped_model_and_a_faster_lidar(world, tmp_path):
    # a 10 Hz lidar and 50 Hz odometry; the model reads 3 scans 1/3 s apart and 10 Hz odometry
    bag_sensor = SensorSpec(scan_period=0.1, velocity_period=0.02)
    rec_cfg = RecordConfig(format="ros2-mcap", intensity=True, ring=False)
    rec = record_bag(
        world,
        tmp_path / "in",
        12,
        2,
        sensor=bag_sensor,
        robot=RobotConfig(sim_rate=50.0),
        cfg=rec_cfg,
    )
    s = replay_bag(tmp_path / "in", tmp_path / "out", Planner.from_pretrained("mtg"))
    assert s.format == "ros2-mcap"
    # the history fills once a cloud 2/3 s older than the newest exists (+- half a scan
    # period): from 0.5 s on (a cloud exactly on that boundary may go either way)
    rel = (rec.cloud_stamp_ns - rec.cloud_stamp_ns[0]) * 1e-9
    assert np.sum(rel < 0.5 - 1e-3) <= s.waiting <= np.sum(rel < 0.5 + 1e-3)
    assert s.plans == 12 - s.waiting > 0
    got = _outputs(tmp_path / "out")
    assert len(got["/mtgnav/trajectories"]) == s.plans
    assert sum(s.statuses.values()) == s.plans


def test_format_conversion_and_overwrite(world, tmp_path):
    record_bag(
        world, tmp_path / "in_sql", 4, 0, sensor=COARSE, cfg=RecordConfig(format="ros2-sqlite3")
    )
    planner = Planner("straight", sensor=COARSE)
    s = replay_bag(tmp_path / "in_sql", tmp_path / "out.bag", planner)
    assert s.format == "ros1" and s.plans == 2
    with pytest.raises(BagError, match="exists"):
        replay_bag(tmp_path / "in_sql", tmp_path / "out.bag", Planner("straight", sensor=COARSE))
    s = replay_bag(
        tmp_path / "in_sql",
        tmp_path / "out.bag",
        Planner("straight", sensor=COARSE),
        ReplayConfig(copy_clouds=False),
        overwrite=True,
    )
    assert "/velodyne_points" not in _outputs(tmp_path / "out.bag")


def test_missing_topic_or_wrong_type_is_named_and_nothing_is_written(world, tmp_path):
    record_bag(world, tmp_path / "in.bag", 3, 0, sensor=COARSE, cfg=RecordConfig(format="ros1"))
    planner = Planner("straight", sensor=COARSE)
    with pytest.raises(
        BagError, match=r"--cloud-topic '/points' is not in the bag.*/velodyne_points"
    ):
        replay_bag(
            tmp_path / "in.bag", tmp_path / "o1.bag", planner, ReplayConfig(cloud_topic="/points")
        )
    with pytest.raises(
        BagError, match=r"--odom-topic '/robot_pose' carries geometry_msgs/msg/PoseStamped, not"
    ):
        replay_bag(
            tmp_path / "in.bag",
            tmp_path / "o2.bag",
            planner,
            ReplayConfig(odom_topic="/robot_pose"),
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.bag"]


def test_a_bag_too_short_for_the_history_says_so(world, tmp_path):
    record_bag(world, tmp_path / "in.bag", 2, 0, sensor=COARSE, cfg=RecordConfig(format="ros1"))
    with pytest.raises(BagError, match="the history never filled"):
        replay_bag(tmp_path / "in.bag", tmp_path / "o.bag", Planner("straight", sensor=COARSE))
    assert not (tmp_path / "o.bag").exists()


def test_a_map_frame_goal_drives_a_navigator_with_the_bags_poses(world, tmp_path):
    rec = record_bag(world, tmp_path / "in.bag", 12, 0, sensor=COARSE,
                     cfg=RecordConfig(format="ros1"))  # fmt: skip
    with BagReader(tmp_path / "in.bag") as bag:
        start = bag.poses("/robot_pose").values[0]
    goal = (float(start[0]) + 30.0 * np.cos(start[2]), float(start[1]) + 30.0 * np.sin(start[2]))
    cfg = ReplayConfig(goal_map=goal, pose_topic="/robot_pose")
    s = replay_bag(tmp_path / "in.bag", tmp_path / "out.bag", Planner("library", sensor=COARSE),
                   cfg)  # fmt: skip
    assert s.clouds == 12 and s.no_pose <= 1  # the last cloud may come after the last pose
    # the navigator plans on the first cloud with a full history (the 3rd), then at 1 Hz
    # (every 3rd cloud): clouds 3, 6 and 9 (the 12th has no pose after it)
    assert s.plans == 3 and sum(s.navigator.values()) == 12 - s.no_pose
    got = _outputs(tmp_path / "out.bag")
    clouds = [_stamp(m) for _, m in got["/velodyne_points"]]
    assert clouds == rec.cloud_stamp_ns.tolist()
    infos = [json.loads(m.data) for _, m in got["/mtgnav/plan"]]
    assert len(infos) == len(got["/mtgnav/path"]) == s.plans
    for info, (_, path) in zip(infos, got["/mtgnav/path"], strict=True):
        said = info["navigator"]
        assert said["status"] in {"driving", "turning", "recovering", "waiting", "yielding"}
        assert said["reason"] and len(said["pose"]) == 3
        assert (said["status"] == "driving") == (len(path.poses) > 0)
    with pytest.raises(ConfigError, match="pose_topic"):
        ReplayConfig(goal_map=(1.0, 2.0))
