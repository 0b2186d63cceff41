"""A dataset from a bag: a recorded drive + its map become samples with ground truth, split by
time blocks with gaps, readable like any other dataset."""

import numpy as np
import pytest

from mtgnav.bags import BagError
from mtgnav.bags.io import Series
from mtgnav.data.config import DatasetConfig
from mtgnav.data.dataset import MTGDataset
from mtgnav.data.from_bag import FromBagConfig, dataset_from_bag, interpolate_poses
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.io import save_semantic_map

COARSE = SensorSpec(azimuth_resolution_deg=1.0)
# the robot's lidar runs at 10 Hz and its odometry at 50 Hz; the model sees 3 Hz and 10 Hz
BAG_SENSOR = SensorSpec(azimuth_resolution_deg=1.0, scan_period=0.1, velocity_period=0.02)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("from_bag")
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    save_semantic_map(world, root / "map.yaml")
    rec = record_bag(
        world,
        root / "drive_mcap",
        n_frames=160,  # 16 s
        seed=1,
        sensor=BAG_SENSOR,
        robot=RobotConfig(sim_rate=50.0),
        cfg=RecordConfig(format="ros2-mcap", cloud_topic="/lidar/points", pose_topic="/pose"),
    )
    return root, rec


def _cfg(**kw):
    base = dict(cloud_topic="/lidar/points", pose_topic="/pose", block_seconds=4.0, gap_seconds=1.0)
    return FromBagConfig(**(base | kw))


@pytest.fixture(scope="module")
def built(recorded):
    root, rec = recorded
    out = root / "ds"
    dataset = DatasetConfig(sensor=COARSE, sample_stride=1, seed=0)
    man = dataset_from_bag(root / "drive_mcap", root / "map.yaml", out, dataset, _cfg())
    return out, man, rec


def test_samples_take_their_history_at_the_models_rates_from_faster_streams(built):
    out, man, rec = built
    ds = MTGDataset(out, "all")
    assert len(ds) == man["counts"]["samples"] > 10
    item = ds[0]
    assert item["ranges"].shape == (3, *COARSE.shape)
    assert item["velocities"].shape == (10, 2) and len(item["gt_paths"]) >= 1
    lidar_t = rec.cloud_stamp_ns * 1e-9
    odom_t = rec.odom_stamp_ns * 1e-9
    for w, shard in enumerate(ds.shards):
        for i in range(len(shard.sample_pose)):
            st = shard.scan_stamp[shard.sample_scans[i]]
            # 3 clouds a scan period (1/3 s) apart: for each slot the nearest cloud of the
            # 10 Hz stream, within half a scan period (as the planner's history picks them)
            for slot, got in zip(st[-1] - np.array([2 / 3, 1 / 3, 0]), st, strict=True):
                nearest = lidar_t[np.argmin(np.abs(lidar_t - slot))]
                assert abs(got - slot) <= 1 / 6 + 1e-6
                assert abs(got - slot) <= abs(nearest - slot) + 1e-6
            assert np.all(np.isin(np.round(st, 6), np.round(lidar_t, 6)))
            # the 10 velocities: the 50 Hz odometry at 0.1 s steps up to the newest scan,
            # interpolated as the planner's streaming history does on the robot
            ot = shard.odom_stamp[shard.sample_odom[i]]
            np.testing.assert_allclose(ot - st[-1], np.arange(-0.9, 0.01, 0.1), atol=1e-6)
            for c in range(2):
                want = np.interp(ot - odom_t[0], odom_t - odom_t[0], rec.drive.odom[:, c])
                np.testing.assert_allclose(shard.odom[shard.sample_odom[i], c], want, atol=1e-5)
            # the sample pose is the true pose at the newest scan
            j = int(np.argmin(np.abs(lidar_t - st[-1])))
            np.testing.assert_allclose(
                shard.sample_pose[i][:2], rec.drive.lidar_poses[j][:2], atol=0.05
            )
        assert w < len(ds.shards)


def test_splits_are_time_blocks_separated_by_gaps(built):
    out, man, _ = built
    ds = MTGDataset(out, "all")
    names = [s.name for s in ds.shards]
    assert len(names) >= 3 and all("-block" in n for n in names)
    split_of = {n: k for k, v in man["splits"].items() for n in v}
    assert sorted(split_of) == sorted(names) and set(split_of.values()) == {"train", "val", "test"}
    times = {s.name: s.scan_stamp[s.sample_scans[:, -1]] for s in ds.shards}
    for a in names:
        for b in names:
            if a < b:
                gap = np.abs(times[a][:, None] - times[b][None, :]).min()
                assert gap >= 1.0 - 1e-6, (a, b, gap)  # never neighbouring frames across blocks
    # within a block, the samples stay in one contiguous stretch of time
    for t in times.values():
        assert t.max() - t.min() < 4.0


def test_ground_truth_matches_the_map_at_the_recorded_pose(built):
    from mtgnav.groundtruth import GroundTruthPlanner
    from mtgnav.spec import TaskSpec
    from mtgnav.world.io import load_map

    out, _, _ = built
    ds = MTGDataset(out, "all")
    world = load_map(out.parent / "map.yaml")
    gt = GroundTruthPlanner(world, TaskSpec()).plan(ds.shards[0].sample_pose[0])
    np.testing.assert_allclose(ds.shards[0].gt(0), gt.paths, atol=1e-5)


def test_missing_topic_and_wrong_type_are_named(recorded, tmp_path):
    root, _ = recorded
    dataset = DatasetConfig(sensor=COARSE)
    bag, m = root / "drive_mcap", root / "map.yaml"
    with pytest.raises(BagError, match=r"--pose-topic '/amcl_pose' is not in the bag"):
        dataset_from_bag(bag, m, tmp_path / "a", dataset, _cfg(pose_topic="/amcl_pose"))
    with pytest.raises(
        BagError, match=r"--odom-topic '/pose' carries geometry_msgs/msg/PoseStamped"
    ):
        dataset_from_bag(bag, m, tmp_path / "b", dataset, _cfg(odom_topic="/pose"))
    with pytest.raises(BagError, match=r"poses in frame\(s\) \['map'\], not the map frame 'world'"):
        dataset_from_bag(bag, m, tmp_path / "c", dataset, _cfg(map_frame="world"))
    assert not (tmp_path / "a").exists()  # nothing written before the checks pass


def test_a_cloud_layout_other_than_the_spec_is_refused(recorded, tmp_path):
    root, _ = recorded
    thirty_two = DatasetConfig(sensor=SensorSpec(n_rings=32, azimuth_resolution_deg=1.0))
    with pytest.raises(BagError, match="do not fit the dataset's sensor spec"):
        dataset_from_bag(root / "drive_mcap", root / "map.yaml", tmp_path / "d", thirty_two, _cfg())


def test_pose_interpolation_takes_the_short_way_round_and_refuses_gaps():
    s = Series(
        np.array([0, 100, 1000], np.int64),
        np.array([[0.0, 0.0, 3.1], [1.0, 2.0, -3.1], [5.0, 5.0, 0.0]]),
        "map",
        "/pose",
    )
    xy, ok = interpolate_poses(s, np.array([50, 100, 500, -5, 2000]), max_gap_ns=200)
    assert ok.tolist() == [True, True, False, False, False]
    np.testing.assert_allclose(xy[0, :2], [0.5, 1.0])
    assert np.cos(xy[0, 2]) == pytest.approx(-1.0, abs=1e-6)  # through +-pi, not through 0
    np.testing.assert_allclose(xy[1], [1.0, 2.0, -3.1])


def test_poses_from_tf_in_a_ros1_bag(tmp_path):
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    save_semantic_map(world, tmp_path / "map.yaml")
    tf = RecordConfig(format="ros1", pose_topic="/tf", pose_type="tf2_msgs/msg/TFMessage")
    record_bag(world, tmp_path / "tf.bag", 30, 3, sensor=COARSE, cfg=tf)
    cfg = FromBagConfig(pose_topic="/tf", block_seconds=3.0, gap_seconds=1.0)
    dataset = DatasetConfig(sensor=COARSE, sample_stride=1)
    man = dataset_from_bag(
        tmp_path / "tf.bag", tmp_path / "map.yaml", tmp_path / "ds", dataset, cfg
    )
    assert man["counts"]["samples"] > 5
    with pytest.raises(BagError, match="no transform 'map' -> 'base_footprint'"):
        dataset_from_bag(
            tmp_path / "tf.bag",
            tmp_path / "map.yaml",
            tmp_path / "ds2",
            dataset,
            FromBagConfig(pose_topic="/tf", base_frame="base_footprint"),
        )
