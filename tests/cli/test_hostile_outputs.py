"""Every command into a full disk ends in one line ``mtgnav: error: <file>: No space left ...``
naming the file it was writing, exit status 2, and leaves nothing behind but folders (no
temporary, no partial set of outputs a rerun would refuse); earlier outputs are refused
without ``--overwrite`` (issue 16, the disk).

The disk is a real one: a tmpfs of 256 kB filled to the last byte, mounted for each test (the
tests need root; without it they are skipped). Writers fail where they really do: Python's
writes, HDF5, safetensors' Rust, rosbags' writers, Matplotlib, Pillow.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_output import error_line

from full_disk import leftovers
from mtgnav.cli import main
from mtgnav.config import save_yaml
from mtgnav.models.config import tiny_sizes
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.training.config import config_for_variant
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.io import save_semantic_map


def fails_on_full_disk(argv: list, capsys, disk: Path, names: str) -> str:
    """Run ``mtgnav argv`` into the full ``disk``: exit 2, one error line naming a file under
    ``disk`` whose path holds ``names``, saying the disk is full; nothing left behind."""
    assert main([str(a) for a in argv]) == 2
    line = error_line(capsys)
    assert f"{disk}/" in line and names in line and "No space left on device" in line, line
    assert ".tmp-" not in line, line  # the user's file, not the temporary
    assert leftovers(disk) == []
    return line


def test_world_generate(full_disk, capsys):
    argv = ["world", "generate", "--size", "40", "--out", full_disk / "m.yaml"]
    fails_on_full_disk(argv, capsys, full_disk, "m.")


def test_plan(full_disk, wall_pcd, capsys):
    argv = ["plan", "--cloud", wall_pcd, "--generator", "straight", "--out", full_disk / "p"]
    fails_on_full_disk(argv, capsys, full_disk, "/p/plan.")


def test_data_synth_writes_no_shard_and_no_hdf5_traceback(full_disk, tmp_path, capsys, tiny_config):
    config = tmp_path / "tiny.yaml"
    save_yaml(tiny_config(frames_per_world=2), config)
    argv = ["data", "synth", "--worlds", "1", "--workers", "1", "--config", config]
    line = fails_on_full_disk([*argv, "--out", full_disk / "ds"], capsys, full_disk, "campus-0000")
    assert "finished worlds are kept" in line


def test_data_build(full_disk, tmp_path, capsys, tiny_config):
    save_semantic_map(generate_campus(CampusConfig(size_m=(60.0, 60.0)), 3), tmp_path / "m.yaml")
    config = tmp_path / "tiny.yaml"
    save_yaml(tiny_config(frames_per_world=2), config)
    argv = ["data", "build", "--map", tmp_path / "m.yaml", "--areas", "1", "--workers", "1"]
    argv += ["--config", config, "--out", full_disk / "ds"]
    fails_on_full_disk(argv, capsys, full_disk, "/ds/worlds/")


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    """A 3 Hz bag of 12 clouds with odometry and poses, and the map it was recorded in."""
    root = tmp_path_factory.mktemp("bag")
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 4)
    save_semantic_map(world, root / "map.yaml")
    sensor = SensorSpec(azimuth_resolution_deg=1.0)
    record_bag(world, root / "drive.bag", 12, 1, sensor=sensor, cfg=RecordConfig(format="ros1"))
    return root


def test_data_from_bag(full_disk, small_bag, tmp_path, capsys, tiny_config):
    config = tmp_path / "tiny.yaml"
    save_yaml(tiny_config(sample_stride=1), config)
    argv = ["data", "from-bag", small_bag / "drive.bag", "--cloud-topic", "/velodyne_points"]
    argv += ["--odom-topic", "/odom", "--pose-topic", "/robot_pose", "--map"]
    argv += [small_bag / "map.yaml", "--block-seconds", "2", "--gap-seconds", "1"]
    argv += ["--config", config, "--out", full_disk / "ds"]
    fails_on_full_disk(argv, capsys, full_disk, "/ds/worlds/")


def test_bag_plan(full_disk, small_bag, capsys):
    argv = ["bag", "plan", small_bag / "drive.bag", "--cloud-topic", "/velodyne_points"]
    argv += ["--odom-topic", "/odom", "--generator", "straight", "--out", full_disk / "o.bag"]
    fails_on_full_disk(argv, capsys, full_disk, "o.bag")


def test_eval(full_disk, tiny_dataset, capsys):
    argv = ["eval", "--generator", "straight", "--data", tiny_dataset, "--split", "all"]
    argv += ["--max-frames", "2", "--figure-frames", "1", "--out", full_disk / "e"]
    fails_on_full_disk(argv, capsys, full_disk, "/e/")


def test_train_names_the_checkpoint_not_a_safetensors_traceback(
    full_disk, tiny_dataset, tmp_path, capsys
):
    cfg = config_for_variant(
        "mtg", model=tiny_sizes(), data=str(tiny_dataset), out=str(full_disk / "run"),
        batch_size=2, epochs=1, max_steps=1, device="cpu", progress=False, tensorboard=False,
    )  # fmt: skip
    save_yaml(cfg, tmp_path / "t.yaml")
    assert main(["train", "--config", str(tmp_path / "t.yaml")]) == 2
    line = error_line(capsys)
    assert f"{full_disk}/run/" in line and "No space left on device" in line, line
    assert "SafetensorError" not in line and ".tmp-" not in line
    assert not [p for p in leftovers(full_disk) if "checkpoints" in p]


def test_navigate_benchmark_with_overwrite_removes_only_the_earlier_outputs(full_disk, capsys):
    (full_disk / "b").mkdir()
    (full_disk / "b" / "old-failure.gif").touch()  # an earlier run's (empty: the disk is full)
    (full_disk / "b" / "notes.txt").touch()  # the user's
    (full_disk / "b" / "drawing.gif").touch()  # the user's too: no recording's name
    argv = ["navigate", "benchmark", "--quick", "--planner", "beeline", "--pairs", "1"]
    assert main([*argv, "--no-gif", "--overwrite", "--out", str(full_disk / "b")]) == 2
    line = error_line(capsys)
    assert f"{full_disk}/b/results.json: No space left on device" in line, line
    assert leftovers(full_disk) == ["b/drawing.gif", "b/notes.txt"]


# ------------------------------------------------------------------------------ overwrites


def test_plan_over_an_earlier_plan_is_refused_without_overwrite(wall_pcd, tmp_path, capsys):
    out = tmp_path / "p"
    argv = ["plan", "--cloud", str(wall_pcd), "--generator", "straight", "--out", str(out)]
    assert main(argv) == 0
    before = (out / "plan.json").read_bytes()
    assert main([*argv, "--goal", "5,1"]) == 2
    line = error_line(capsys)
    assert f"--out {out}: holds earlier results (plan.json)" in line and "--overwrite" in line
    assert (out / "plan.json").read_bytes() == before
    assert main([*argv, "--goal", "5,1", "--overwrite"]) == 0
    assert json.loads((out / "plan.json").read_text())["goal"] == [5.0, 1.0]


def test_navigate_and_benchmark_refuse_earlier_results_without_overwrite(tmp_path, capsys):
    run, bench = tmp_path / "run", tmp_path / "bench"
    run.mkdir()
    bench.mkdir()
    (run / "run.gif").write_bytes(b"earlier")
    (bench / "straight-success.mcap").write_bytes(b"earlier")
    (bench / "notes.txt").write_text("mine")
    argv = ["navigate", "--world", "3", "--planner", "beeline", "--out", str(run)]
    assert main(argv) == 2
    assert f"--out {run}: holds earlier results (run.gif)" in error_line(capsys)
    argv = ["navigate", "benchmark", "--quick", "--planner", "beeline", "--out", str(bench)]
    assert main(argv) == 2
    assert f"--out {bench}: holds earlier results (straight-success.mcap)" in error_line(capsys)
    assert (run / "run.gif").read_bytes() == b"earlier"
    assert (bench / "straight-success.mcap").read_bytes() == b"earlier"
