"""`navigate` writes all of run.json, run.gif and run.mcap or none of them: a full disk is one
error naming the file, a goal at the start is refused before anything is written, and so is a
negative campus seed (issue 16)."""

import errno
import os

import pytest
from nav_worlds import settings

import mtgnav.navigation.commands as commands
from full_disk import leftovers
from mtgnav.cli import main
from mtgnav.errors import user_message
from mtgnav.navigation.world import NavigationError
from mtgnav.world.io import save_semantic_map


def error_line(capsys) -> str:
    """The command's one stderr line, ``mtgnav: error: ...`` (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert err.startswith("mtgnav: error: ") and "\n" not in err, err
    return err


def test_navigate_leaves_no_run_json_when_its_gif_or_mcap_fails(
    lane, tmp_path, monkeypatch, capsys
):
    def full(run, world, goal, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    monkeypatch.setattr(commands, "write_mcap", full)
    out = tmp_path / "run"
    with pytest.raises(OSError, match="No space") as e:
        commands.navigate_command(
            str(tmp_path / "lane.yaml"), "beeline", out, (5.0, 6.0, 0.0), (12.0, 6.0), seed=3,
            settings=settings(), progress=False,
        )  # fmt: skip
    assert e.value.filename == str(out / "run.mcap")
    assert sorted(p.name for p in out.iterdir()) == []  # the GIF written first is gone too


def test_navigate_into_a_full_disk(full_disk, lane, tmp_path):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    with pytest.raises(OSError) as e:
        commands.navigate_command(str(tmp_path / "lane.yaml"), "beeline", full_disk / "run",
                         (5.0, 6.0, 0.0), (12.0, 6.0), seed=3, settings=settings(),
                         progress=False)  # fmt: skip
    line = user_message(e.value)
    assert line.startswith(f"{full_disk}/run/run.") and "No space left" in line, line
    assert leftovers(full_disk) == []


def test_a_goal_within_the_goal_radius_of_the_start_is_refused_before_writing(lane, tmp_path):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    out = tmp_path / "run"
    with pytest.raises(NavigationError, match="within the goal radius"):
        commands.navigate_command(str(tmp_path / "lane.yaml"), "beeline", out, (5.0, 6.0, 0.0),
                                  (6.0, 6.5), settings=settings(), progress=False)  # fmt: skip
    assert not out.exists()


@pytest.mark.parametrize("world", ["--world=-3", "--world=-0003"])
def test_a_negative_campus_seed_is_one_line(world, capsys, tmp_path):
    assert main(["navigate", world, "--planner", "beeline", "--out", str(tmp_path / "r")]) == 2
    line = error_line(capsys)
    assert f"--world {world[8:]}: a campus seed is a non-negative integer" in line, line
    assert not (tmp_path / "r").exists()


def test_the_quick_benchmark_drives_a_learned_planner_with_its_own_lidar():
    from mtgnav.navigation.benchmark import BenchmarkConfig
    from mtgnav.planning import Planner

    quick = BenchmarkConfig.quick()
    assert quick.settings.sensor.azimuth_resolution_deg == 1.0
    assert commands._quick_sensor(quick, ["geometric", "beeline"]) == quick
    cfg = commands._quick_sensor(quick, ["geometric", "mtg"])
    shipped = Planner("mtg")
    assert cfg.settings.sensor == shipped.sensor
    assert cfg.settings.campus == quick.settings.campus and cfg.pairs == quick.pairs
    Planner("mtg", sensor=cfg.settings.sensor)  # the beam layout fits: no PlanningError
