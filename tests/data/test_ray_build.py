"""The dataset build on Ray: the local build's dataset and id, resumable, errors as one line."""

from __future__ import annotations

import sys

import pytest

import mtgnav
from mtgnav.config import ConfigError
from mtgnav.data.areas import area_specs
from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.format import DatasetError, read_manifest
from mtgnav.data.ray_build import _ray_world, check_shard_visible
from mtgnav.world.campus import generate_campus
from mtgnav.world.io import save_semantic_map


@pytest.fixture(scope="session")
def ray_session():
    """One local Ray instance of 2 CPUs for the whole session (its start-up takes seconds)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


def test_three_worlds_on_ray_are_the_local_dataset_id_included(
    ray_session, tiny_config, tiny_dataset, tmp_path
):
    out = tmp_path / "ray"
    man = build_dataset(tiny_config(seed=6), synth_specs(3, 6), out, progress=False, executor="ray")
    local = read_manifest(tiny_dataset)
    assert man == read_manifest(out)
    assert man["id"] == local["id"]
    assert man["worlds"] == local["worlds"]  # shard checksums, counts, stats: all equal
    assert ray_session.is_initialized()  # a session it did not start is left running


def test_a_resumed_ray_build_rebuilds_only_the_missing_shard(ray_session, tiny_config, tmp_path):
    out = tmp_path / "ds"
    cfg = tiny_config(seed=2, frames_per_world=3)
    first = build_dataset(cfg, synth_specs(2, 2), out, workers=1, progress=False)
    (out / first["worlds"][0]["file"]).unlink()
    kept = out / first["worlds"][1]["file"]
    mtime = kept.stat().st_mtime_ns
    again = build_dataset(cfg, synth_specs(2, 2), out, progress=False, executor="ray")
    assert again["id"] == first["id"]
    assert kept.stat().st_mtime_ns == mtime


def test_map_areas_ship_with_the_tasks_and_match_the_local_build(
    ray_session, tiny_config, tmp_path
):
    cfg = tiny_config(seed=1, frames_per_world=2)
    world = generate_campus(cfg.campus, 11)
    map_path = tmp_path / "campus.yaml"
    save_semantic_map(world, map_path)
    specs = area_specs(str(map_path), world, 2, 1, {}, cfg.task)
    extra = {"map": str(map_path)}
    local = build_dataset(cfg, specs, tmp_path / "local", 1, extra, False)
    ray = build_dataset(cfg, specs, tmp_path / "ray", None, extra, False, executor="ray")
    assert ray["id"] == local["id"] and ray["worlds"] == local["worlds"]


def test_a_shard_that_cannot_be_written_is_one_dataset_error(ray_session, tiny_config, tmp_path):
    out = tmp_path / "ds"
    (out / "worlds" / "campus-0000.h5").mkdir(parents=True)  # a folder where the shard goes
    cfg = tiny_config(seed=3, frames_per_world=2)
    with pytest.raises(DatasetError, match="campus-0000.h5: cannot write the shard") as info:
        build_dataset(cfg, synth_specs(1, 3), out, progress=False, executor="ray")
    assert type(info.value) is DatasetError  # the task's own error, not Ray's wrapper
    assert not (out / "manifest.json").exists()


def test_ray_asked_without_ray_installed_says_how_to_install_it(monkeypatch, tiny_config, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ConfigError, match=r"pip install 'mtgnav\[ray\]'"):
        build_dataset(tiny_config(), synth_specs(1, 0), tmp_path / "ds", executor="ray")
    assert not (tmp_path / "ds").exists()  # refused before anything was made


def test_unknown_executor_and_address_without_ray_are_refused(tiny_config, tmp_path):
    with pytest.raises(ConfigError, match="--executor 'dask'"):
        build_dataset(tiny_config(), synth_specs(1, 0), tmp_path / "a", executor="dask")
    with pytest.raises(ConfigError, match="--address head:6379.*needs --executor ray"):
        build_dataset(tiny_config(), synth_specs(1, 0), tmp_path / "b", address="head:6379")


def test_a_shard_written_to_a_node_s_own_disk_is_named_with_the_node(tmp_path):
    entry = {"name": "campus-0003", "file": "worlds/campus-0003.h5", "bytes": 1234}
    with pytest.raises(DatasetError, match="campus-0003.h5: .* on Ray node n7 but is missing"):
        check_shard_visible(tmp_path, {"entry": entry, "node": "n7"})
    (tmp_path / "worlds").mkdir()
    (tmp_path / "worlds" / "campus-0003.h5").write_bytes(b"x" * 1234)
    check_shard_visible(tmp_path, {"entry": entry, "node": "n7"})


def test_a_node_with_another_mtgnav_version_builds_nothing(tmp_path):
    out = tmp_path / "ds"
    job = (synth_specs(1, 0)[0], {}, str(out), "settings-id")
    expected = rf"runs mtgnav {mtgnav.__version__}, the driver 0\.0\.9"
    with pytest.raises(DatasetError, match=expected):
        _ray_world(job, None, "0.0.9")  # the task's body, as a node would run it
    assert not out.exists()
