"""The data defects of issue 15: no scan from inside a solid, the mount height a user sets is
the one simulated, and the same dataset id whatever the worker and thread counts."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mtgnav.data.simulation as simulation
from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.data.builder import PORTABLE_NUMPY, build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig, pin_mount_height
from mtgnav.data.format import read_manifest, read_shard
from mtgnav.data.simulation import simulate_world, solid_poses
from mtgnav.data.stats import dataset_stats, format_stats
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap
from mtgnav.world.scene import build_scene

SRC = Path(__file__).resolve().parents[2] / "src"


def _plaza_with_kiosk() -> SemanticMap:
    """A 40 m x 40 m sidewalk plaza with a 1 m x 1 m kiosk (OBSTACLE) at (10, 10)."""
    classes = np.full((400, 400), int(Cls.SIDEWALK), np.uint8)
    classes[95:105, 95:105] = Cls.OBSTACLE
    return SemanticMap(classes, 0.1, (0.0, 0.0), "plaza")


def test_solid_poses_are_those_on_buildings_bushes_obstacles_and_trunks():
    m = _plaza_with_kiosk()
    scene = build_scene(m, seed=0)
    poses = np.array([[10.0, 10.0, 0.0], [20.0, 20.0, 1.0], [-5.0, 3.0, 0.0], [9.55, 10.4, 2.0]])
    assert solid_poses(m, scene, poses).tolist() == [True, False, False, True]


def test_samples_with_a_scan_from_inside_a_solid_are_dropped_and_counted(tiny_config, monkeypatch):
    m = _plaza_with_kiosk()
    real_drive = simulation.drive

    def drive_through_the_kiosk(*args, **kw):
        dr = real_drive(*args, **kw)
        dr.lidar_poses[10:14, :2] = (10.0, 10.0)  # four scans from inside the kiosk
        return dr

    monkeypatch.setattr(simulation, "drive", drive_through_the_kiosk)
    cfg = tiny_config(frames_per_world=30, mount_height_range=None)
    rec = simulate_world(m, "plaza", 3, cfg)
    scene = build_scene(m, cfg.scene, 0)
    assert not solid_poses(m, scene, rec.scan_pose).any()
    assert rec.stats["solid_pose_samples"] > 0
    assert np.all(rec.scan_ranges.reshape(len(rec.scan_ranges), -1).max(axis=1) > 0)
    assert len(rec.sample_pose) == 30  # dropped samples are replaced by later ones


def test_stats_report_the_samples_dropped_for_a_pose_inside_a_solid(tiny_dataset):
    st = dataset_stats(tiny_dataset)
    assert (
        st["solid_pose_samples_dropped"]
        == read_manifest(tiny_dataset)["counts"]["solid_pose_samples"]
    )
    assert "samples dropped for a pose inside a solid" in format_stats(st)


def test_a_mount_height_the_user_sets_turns_the_range_off_or_conflicts_with_a_given_one():
    data = to_dict(DatasetConfig())
    data["sensor"]["mount_height"] = 0.9
    assert pin_mount_height(data, {"sensor.mount_height"})["mount_height_range"] is None
    assert tuple(pin_mount_height(data, {"seed"})["mount_height_range"]) == (0.4, 1.0)
    with pytest.raises(ConfigError, match="mount_height_range=null"):
        pin_mount_height(data, {"sensor.mount_height", "mount_height_range"})
    data["mount_height_range"] = None
    assert pin_mount_height(data, {"sensor.mount_height", "mount_height_range"}) == data


def test_a_config_files_height_is_simulated_unless_the_file_also_gives_a_range():
    data = to_dict(DatasetConfig())
    data["sensor"]["mount_height"] = 0.9
    alone = pin_mount_height(data, set(), {"sensor", "sensor.mount_height"})
    assert alone["mount_height_range"] is None
    saved = pin_mount_height(data, set(), {"sensor.mount_height", "mount_height_range"})
    assert tuple(saved["mount_height_range"]) == (0.4, 1.0)  # a saved config: the range decides
    # the command line's height wins over a file's range
    assert (
        pin_mount_height(data, {"sensor.mount_height"}, {"mount_height_range"})[
            "mount_height_range"
        ]
        is None
    )


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    full = os.environ | {"PYTHONPATH": str(SRC)} | (env or {})
    return subprocess.run(
        [sys.executable, "-m", "mtgnav.cli", *args], capture_output=True, text=True, env=full
    )


def test_set_mount_height_is_the_height_of_the_simulated_lidar(tmp_path):
    """On the scans, not the metadata: each return of the lowest ring (-15 deg) at range r lies
    r * sin(15 deg) below the sensor, on the scene's surface at its point; so the sensor stands
    at surface + r * sin(15 deg), the mount height above the ground under the robot."""
    out = tmp_path / "ds"
    p = _cli("data", "synth", "--out", str(out), "--worlds", "1", "--frames-per-world", "8",
             "--seed", "11", "--workers", "1", "--set", "sensor.mount_height=0.9",
             "--set", "campus.size_m=[80,80]")  # fmt: skip
    assert p.returncode == 0, p.stderr
    man = read_manifest(out)
    shard = read_shard(out / man["worlds"][0]["file"])
    cfg = from_dict(DatasetConfig, man["settings"])
    seeds = np.random.default_rng(man["worlds"][0]["seed"]).integers(0, 2**31 - 1, size=4)
    scene = build_scene(shard.world, cfg.scene, int(seeds[1]))  # as simulate_world draws it
    geo = cfg.sensor.geometry()
    el = geo.elevations[0]
    heights = []
    for k, pose in enumerate(shard.scan_pose):
        r = shard.ranges(np.array([k]))[0, 0].astype(np.float64)
        hit = r > 0
        az = geo.azimuths[hit] + pose[2]
        s = r[hit] * np.cos(el)
        xy = pose[:2] + np.stack([s * np.cos(az), s * np.sin(az)], axis=-1)
        rc = shard.world.frame.world_to_cell(xy)
        ok = shard.world.frame.contains(rc)
        surface = scene.top[rc[ok, 0], rc[ok, 1]]
        sensor_z = surface - r[hit][ok] * np.sin(el)
        heights.append(sensor_z - scene.ground_at(pose[:2]))
    assert np.median(np.concatenate(heights)) == pytest.approx(0.9, abs=0.01)
    assert np.all(shard.sample_mount_height == np.float32(0.9))


def test_set_mount_height_with_a_range_is_refused_naming_both(tmp_path):
    both = ["--set", "sensor.mount_height=0.9", "--set", "mount_height_range=[0.4,1.0]"]
    p = _cli("data", "synth", "--out", str(tmp_path / "ds"), "--worlds", "1", *both)
    assert p.returncode != 0
    assert "sensor.mount_height=0.9" in p.stderr and "mount_height_range" in p.stderr
    assert not (tmp_path / "ds" / "manifest.json").exists()


def test_same_id_with_other_worker_and_thread_counts(tiny_config, tmp_path, tiny_dataset):
    out = tmp_path / "again"
    saved = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "2"  # the workers' numba and OpenMP thread pools
    os.environ["OMP_NUM_THREADS"] = "2"
    try:
        build_dataset(tiny_config(seed=6), synth_specs(3, 6), out, workers=3, progress=False)
    finally:
        os.environ["NUMBA_NUM_THREADS"] = saved or "1"
        os.environ["OMP_NUM_THREADS"] = "1"
    assert read_manifest(tiny_dataset)["id"] == read_manifest(out)["id"]


_SCAN_SCRIPT = """
import hashlib, numba, numpy as np
from mtgnav.sensors.lidar import Lidar
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.scene import build_scene
m = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
scene = build_scene(m, seed=4)
h = hashlib.sha256()
for i, pose in enumerate([(20.0, 30.0, 0.3), (40.0, 40.0, -2.0), (60.0, 15.0, 1.0)]):
    s = Lidar(SensorSpec()).scan(scene, np.array(pose), None, np.random.default_rng(i))
    h.update(s.ranges.tobytes() + s.intensity.tobytes())
print(numba.get_num_threads(), h.hexdigest())
"""


def test_scans_are_the_same_bytes_with_one_or_two_raycaster_threads():
    outs = []
    for n in ("1", "2"):
        env = os.environ | {"PYTHONPATH": str(SRC), "NUMBA_NUM_THREADS": n} | PORTABLE_NUMPY
        p = subprocess.run(
            [sys.executable, "-c", _SCAN_SCRIPT], capture_output=True, text=True, env=env
        )
        assert p.returncode == 0, p.stderr
        outs.append(p.stdout.split())
    assert [o[0] for o in outs] == ["1", "2"]
    assert outs[0][1] == outs[1][1]


def test_build_workers_load_numpy_without_the_machine_dependent_kernels():
    """The environment the build's processes start with switches NumPy's dispatch to its
    x86-64-v2 baseline kernels: a process started with it enables none of its other targets."""
    env = os.environ | PORTABLE_NUMPY
    code = (
        "import json, numpy._core._multiarray_umath as u; "
        "print(json.dumps([u.__cpu_features__[k] for k in u.__cpu_dispatch__]))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert not any(json.loads(p.stdout))
