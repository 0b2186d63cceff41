"""Hostile inputs to ``mtgnav plan``, ``export`` and ``bag plan``: one line ``mtgnav: error: ...``
naming the user's file, exit status 2, nothing lost or half-written."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import pytest
from cli_output import error_line

from mtgnav.bags import BagReader
from mtgnav.cli import main
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus

HEADER = """# .PCD v0.7
VERSION 0.7
FIELDS x y z
SIZE 4 4 4
TYPE F F F
COUNT 1 1 1
WIDTH {n}
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS {n}
DATA ascii
"""


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "header lacks or garbles"),  # an empty file: no pydantic dump in the message
        (HEADER.format(n=3) + "nan nan nan\n" * 3, "NaN"),
        (HEADER.format(n=0), "empty"),
        (HEADER.format(n=5) + "1 2 3\n", "declares POINTS 5 but it holds 1"),
    ],
    ids=["empty-file", "all-nan", "no-points", "truncated"],
)
def test_plan_names_the_bad_pcd_file(tmp_path, capsys, text, expected):
    bad = tmp_path / "bad.pcd"
    bad.write_text(text)
    out = tmp_path / "o"
    assert main(["plan", "--cloud", str(bad), "--generator", "straight", "--out", str(out)]) == 2
    line = error_line(capsys)
    assert f"{bad}: " in line and expected in line, line
    assert "pydantic" not in line
    assert not out.exists()


def test_an_unwritable_out_names_the_users_file_not_the_temporary(
    tmp_path, wall_pcd, capsys, monkeypatch
):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".tmp-plan.json.x"))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    out = tmp_path / "o"
    assert main(["plan", "--cloud", str(wall_pcd), "--generator", "straight", "--out", str(out)])
    line = error_line(capsys)
    assert f"{out / 'plan.json'}: " in line and "Permission denied" in line, line
    assert ".tmp-" not in line


@pytest.fixture(scope="module")
def drive_bag(tmp_path_factory):
    world = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 5)
    path = tmp_path_factory.mktemp("bag") / "drive.bag"
    record_bag(world, path, 8, 0, sensor=SensorSpec(), cfg=RecordConfig(format="ros1"))
    return path


def bag_plan_argv(bag, out) -> list[str]:
    """``mtgnav bag plan`` of the recorded drive's lidar and odometry into ``out``."""
    argv = ["bag", "plan", str(bag), "--cloud-topic", "/velodyne_points", "--odom-topic", "/odom"]
    return argv + ["--generator", "straight", "--out", str(out)]


@pytest.mark.parametrize("overwrite", [False, True])
def test_bag_plan_refuses_to_write_over_its_input(drive_bag, capsys, overwrite):
    before = drive_bag.read_bytes()
    argv = bag_plan_argv(drive_bag, drive_bag)
    assert main(argv + (["--overwrite"] if overwrite else [])) == 2
    line = error_line(capsys)
    assert "input bag" in line or "--overwrite" in line, line
    assert drive_bag.read_bytes() == before
    with BagReader(drive_bag) as bag:
        assert "/odom" in bag.topics and "/mtgnav/path" not in bag.topics


def test_bag_plan_into_an_unwritable_folder_names_the_out_bag(
    drive_bag, tmp_path, capsys, monkeypatch
):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".tmp-plans.bag.x"))

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    out = tmp_path / "plans.bag"
    assert main(bag_plan_argv(drive_bag, out)) == 2
    line = error_line(capsys)
    assert f"{out}: " in line and ".tmp-" not in line, line
    assert not out.exists()


def test_bag_plan_with_a_topic_of_the_wrong_type_lists_the_bags_topics(drive_bag, tmp_path, capsys):
    argv = ["bag", "plan", str(drive_bag), "--cloud-topic", "/odom", "--odom-topic", "/odom"]
    argv += ["--generator", "straight", "--out", str(tmp_path / "p.bag")]
    assert main(argv) == 2
    line = error_line(capsys)
    assert f"{drive_bag}: --cloud-topic '/odom' carries nav_msgs/msg/Odometry" in line, line
    assert "its topics: " in line and "/velodyne_points (sensor_msgs/msg/PointCloud2)" in line
    assert not (tmp_path / "p.bag").exists()


def test_a_closed_pipe_is_not_reported_as_an_error(drive_bag):
    """``mtgnav bag info X | head -1``: the reader leaving early is no ``mtgnav: error``."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # every write to stdout now fails with EPIPE
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "mtgnav.cli", "bag", "info", str(drive_bag)],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write_end)
    assert proc.stderr == "" and proc.returncode == 1, proc.stderr


def test_bag_plan_with_a_map_goal_needs_a_pose_topic(drive_bag, tmp_path, capsys):
    argv = bag_plan_argv(drive_bag, tmp_path / "o.bag") + ["--goal-map", "10,20"]
    assert main(argv) == 2
    assert "pose_topic" in error_line(capsys)
    argv += ["--pose-topic", "/nonesuch"]
    assert main(argv) == 2
    assert "/nonesuch" in error_line(capsys)
