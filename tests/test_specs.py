"""The task and the sensor, defined once: a dataset built for a non-default sensor (lidar at
0.9 m, 4 Hz) and robot radius stores them, and the model trained on it, every peer made for it
and the evaluation use them; a checkpoint of another sensor is refused by name."""

import json

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.dataset import MTGDataset, manifest_specs
from mtgnav.data.format import DatasetError
from mtgnav.evaluation.report import evaluate_dataset
from mtgnav.generators.api import make_generator
from mtgnav.models.checkpoint import CheckpointError, load_model
from mtgnav.models.config import tiny_sizes
from mtgnav.simulation.drive import RobotConfig
from mtgnav.spec import SensorSpec, TaskSpec, spec_mismatch
from mtgnav.training import config_for_variant, train

SENSOR = SensorSpec(azimuth_resolution_deg=1.0, mount_height=0.9, scan_period=0.25)
TASK = TaskSpec(robot_radius=0.35)
PEERS = ("geometric", "library", "straight", "random")


@pytest.fixture(scope="module")
def tall_dataset(tmp_path_factory, tiny_config):
    out = tmp_path_factory.mktemp("tall") / "ds"
    # 40 Hz simulation: whole ticks for the 4 Hz lidar and the 10 Hz odometry; no range of
    # mount heights, so every world is simulated at SENSOR's 0.9 m.
    cfg = tiny_config(
        seed=6,
        sensor=SENSOR,
        task=TASK,
        robot=RobotConfig(sim_rate=40.0),
        mount_height_range=None,
    )
    build_dataset(cfg, synth_specs(3, 6), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def tall_run(tall_dataset, tmp_path_factory):
    cfg = config_for_variant(
        "mtg",
        data=str(tall_dataset),
        out=str(tmp_path_factory.mktemp("tallrun") / "run"),
        model={**tiny_sizes(), "encoder": "bev"},  # the encoder that motion-compensates
        max_steps=2,
        batch_size=2,
        device="cpu",
        progress=False,
        tensorboard=False,
    )
    return train(cfg)


def test_the_manifest_stores_the_specs_and_the_scans_follow_them(tall_dataset):
    man = json.loads((tall_dataset / "manifest.json").read_text())
    assert SensorSpec.from_dict(man["sensor"]) == SENSOR
    assert TaskSpec.from_dict(man["task"]) == TASK
    ds = MTGDataset(tall_dataset, "all")
    assert ds.sensor == SENSOR and ds.task == TASK and ds.profile == TASK.profile
    stamps = ds.shards[0].scan_stamp
    assert np.allclose(np.diff(stamps)[:3], 0.25)  # consecutive scans of the first sample
    assert ds[0]["ranges"].shape == (3, *SENSOR.shape)
    assert all(np.all(s.sample_mount_height == np.float32(0.9)) for s in ds.shards)


def test_the_trained_model_carries_the_specs_and_its_encoder_uses_them(tall_run):
    for path in (tall_run.last, tall_run.best):
        model, meta = load_model(path)
        assert meta.sensor == SENSOR and meta.task == TASK
        assert model.sensor == SENSOR and model.task == TASK
        points = model.lidar.points  # the bev encoder's motion-compensated points
        assert points.sensor.mount_height == 0.9 and points.sensor.scan_period == 0.25
    saved = json.loads((tall_run.last / "checkpoint.json").read_text())
    assert saved["dataset"]["sensor"]["mount_height"] == 0.9
    assert "mount_height" not in saved["config"]["model"]


def test_every_peer_made_for_the_dataset_uses_its_specs(tall_dataset):
    ds = MTGDataset(tall_dataset, "all", verify=False)
    for name in PEERS:
        peer = make_generator(name, task=ds.task, sensor=ds.sensor)
        assert peer.sensor.mount_height == 0.9 and peer.sensor.scan_period == 0.25, name
        assert peer.task.robot_radius == 0.35, name
        out = peer.generate(ds.observation(0))
        assert out.trajectories.shape == (TASK.k, TASK.n_waypoints, 2), name


def test_evaluation_uses_the_dataset_specs_and_refuses_another_sensor(
    tall_dataset, tall_run, tmp_path
):
    summary = evaluate_dataset(
        [str(tall_run.last), "geometric"],
        tall_dataset,
        "all",
        tmp_path / "ok",
        max_frames=2,
        progress=False,
    )
    assert "geometric" in summary and len(summary) == 4  # + the oracle, the run refined on its head
    with pytest.raises(CheckpointError, match=r"mount_height 0.6 vs 0.9.*scan_period"):
        evaluate_dataset(["mtg"], tall_dataset, "all", tmp_path / "bad", progress=False)
    assert not (tmp_path / "bad" / "results.json").exists()


def test_a_simulation_that_cannot_tick_at_the_sensor_rate_is_refused(tiny_config):
    with pytest.raises(ConfigError, match=r"sim_rate 30.*scan_period"):
        tiny_config(sensor=SENSOR)


def test_a_manifest_from_before_the_specs_reads_as_its_specs():
    settings = {
        "lidar": {
            "n_rings": 16,
            "elevation_min_deg": -15.0,
            "elevation_max_deg": 15.0,
            "azimuth_resolution_deg": 0.2,
            "hfov_deg": 360.0,
            "max_range": 100.0,
            "min_range": 0.4,
            "mount_height": 0.6,
            "dropout": 0.005,
        },
        "robot": {"lidar_rate": 3.0, "odom_rate": 10.0, "robot_radius": 0.3},
        "groundtruth": {
            "distance": 15.0,
            "fov_deg": 120.0,
            "n_waypoints": 16,
            "profile": "offroad",
            "robot_radius": 0.3,
        },
        "n_scans": 3,
        "n_velocities": 10,
    }
    task, sensor = manifest_specs({"settings": settings}, "old/manifest.json")
    assert task == TaskSpec(profile="offroad")
    assert spec_mismatch(SensorSpec(), sensor, "default vs old") is None
    del settings["robot"]["lidar_rate"]
    with pytest.raises(DatasetError, match="old/manifest.json.*lidar_rate"):
        manifest_specs({"settings": settings}, "old/manifest.json")


@pytest.mark.parametrize(
    "cls, fields, message",
    [
        (TaskSpec, {"k": 10**9}, "TaskSpec.k 1,000,000,000 exceeds the bound 256"),
        (TaskSpec, {"n_waypoints": 10**6}, "TaskSpec.n_waypoints 1,000,000 exceeds the bound"),
        (TaskSpec, {"horizon": 1e9}, "TaskSpec.horizon 1,000,000,000.0 m exceeds the bound"),
        (SensorSpec, {"azimuth_resolution_deg": 1e-9}, r"3\.6e\+11 columns over hfov_deg 360"),
        (SensorSpec, {"azimuth_resolution_deg": 1e-300}, "more than the bound 36,000"),
        (SensorSpec, {"n_rings": 10**12}, "SensorSpec.n_rings 1,000,000,000,000 exceeds"),
        (SensorSpec, {"n_scans": 100, "n_velocities": 400}, "SensorSpec.n_scans 100 exceeds"),
        (
            SensorSpec,
            {"n_rings": 512, "azimuth_resolution_deg": 0.01, "n_scans": 3},
            "range values per observation, more than the bound",
        ),
    ],
)
def test_spec_sizes_are_bounded_before_anything_is_allocated(cls, fields, message):
    with pytest.raises(ConfigError, match=message):
        cls(**fields)


def test_the_bounds_leave_real_sensors_and_tasks_alone():
    SensorSpec(n_rings=128, azimuth_resolution_deg=0.1)  # an OS1-128 at 3600 columns
    TaskSpec(k=20, n_waypoints=32, horizon=30.0)
