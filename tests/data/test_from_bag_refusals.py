"""`data from-bag` refuses, before writing, what would give a dataset that is not of this bag
and this map: an output inside the bag, a map the poses do not fit, twists that are NaN; and
builds one from a bag without odometry with ``odom_source="lidar"`` (issue 16)."""

import numpy as np
import pytest

import mtgnav.simulation.record as record
from mtgnav.bags import BagError
from mtgnav.data.config import DatasetConfig
from mtgnav.data.format import DatasetError
from mtgnav.data.from_bag import LIDAR_ODOMETRY_NOTE, FromBagConfig, dataset_from_bag
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world import Cls, SemanticMap
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.io import save_semantic_map

SENSOR = SensorSpec(azimuth_resolution_deg=1.0)
DATASET = DatasetConfig(sensor=SENSOR, sample_stride=1)
CFG = FromBagConfig(block_seconds=3.0, gap_seconds=1.0)


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """A ROS 1 bag of 15 clouds at 3 Hz (odometry, poses) and the campus it was recorded in."""
    root = tmp_path_factory.mktemp("refusals")
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    save_semantic_map(world, root / "map.yaml")
    record_bag(world, root / "drive.bag", 15, 1, sensor=SENSOR, cfg=RecordConfig(format="ros1"))
    return root, world


@pytest.mark.parametrize("inside", ["drive.bag", "drive.bag/ds"])
def test_an_output_in_the_bag_is_refused(drive, inside):
    root, _ = drive
    with pytest.raises(DatasetError, match="is \\(or holds, or lies inside\\) the input bag"):
        dataset_from_bag(root / "drive.bag", root / "map.yaml", root / inside, DATASET, CFG)


def test_an_output_holding_the_bag_is_refused(drive, tmp_path):
    root, _ = drive
    with pytest.raises(DatasetError, match="the input bag"):
        dataset_from_bag(root / "drive.bag", root / "map.yaml", root, DATASET, CFG)


def test_the_map_of_another_place_is_refused_with_the_share_off_the_map(drive, tmp_path):
    root, world = drive
    elsewhere = SemanticMap(world.classes, world.resolution, (500.0, 500.0), "elsewhere")
    save_semantic_map(elsewhere, tmp_path / "other.yaml")
    out = tmp_path / "ds"
    with pytest.raises(DatasetError, match=r"do not fit the map .*100% fall off the map and 0%"):
        dataset_from_bag(root / "drive.bag", tmp_path / "other.yaml", out, DATASET, CFG)
    assert not out.exists()


def test_poses_on_ground_the_robot_cannot_cross_are_refused(drive, tmp_path):
    root, world = drive
    classes = np.full_like(world.classes, int(Cls.GRASS))
    classes[:3] = Cls.SIDEWALK  # a strip along the edge: the map has traversable ground
    grass = SemanticMap(classes, world.resolution, world.origin, "grass")
    save_semantic_map(grass, tmp_path / "grass.yaml")
    with pytest.raises(DatasetError, match=r"0% fall off the map and 100% on ground a sidewalk"):
        dataset_from_bag(root / "drive.bag", tmp_path / "grass.yaml", tmp_path / "ds", DATASET, CFG)


def test_nan_twists_are_refused_like_bag_plan_refuses_them(drive, tmp_path, monkeypatch):
    root, world = drive

    def nan_drive(*args, **kwargs):
        dr = drive_fn(*args, **kwargs)
        dr.odom[::2] = np.nan  # half of the readings
        dr.odom[1::4, 1] = np.inf
        return dr

    drive_fn = record.drive
    monkeypatch.setattr(record, "drive", nan_drive)
    record_bag(world, tmp_path / "nan.bag", 15, 1, sensor=SENSOR, cfg=RecordConfig(format="ros1"))
    with pytest.raises(BagError, match=r"of \d+ readings on --odom-topic '/odom' \(75%\) are not"):
        dataset_from_bag(tmp_path / "nan.bag", root / "map.yaml", tmp_path / "ds", DATASET, CFG)
    assert not (tmp_path / "ds").exists()


def test_a_bag_without_odometry_names_the_lidar_option(drive, tmp_path):
    root, world = drive
    no_odom = RecordConfig(format="ros1", odom_topic=None)
    record_bag(world, tmp_path / "lidar.bag", 15, 1, sensor=SENSOR, cfg=no_odom)
    with pytest.raises(BagError, match="'/odom' is not in the bag.*--odom-source lidar"):
        dataset_from_bag(tmp_path / "lidar.bag", root / "map.yaml", tmp_path / "ds", DATASET, CFG)
    lidar = FromBagConfig(block_seconds=3.0, gap_seconds=1.0, odom_source="lidar", odom_topic=None)
    man = dataset_from_bag(
        tmp_path / "lidar.bag", root / "map.yaml", tmp_path / "ds", DATASET, lidar
    )
    assert man["counts"]["samples"] > 0
    assert man["from_bag"]["odometry"] == LIDAR_ODOMETRY_NOTE
    assert man["warnings"] == [f"odometry_estimated: {LIDAR_ODOMETRY_NOTE}"]
