"""`mtgnav navigate` and `mtgnav navigate benchmark` from the command line."""

import csv
import json

import pytest
from nav_worlds import settings

from mtgnav.cli import main
from mtgnav.navigation.benchmark import QUICK_PLANNERS
from mtgnav.navigation.commands import navigate_command
from mtgnav.world.io import save_semantic_map


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("nav") / "quick"
    assert main(["navigate", "benchmark", "--quick", "--pairs", "1", "--out", str(out)]) == 0
    return out


def test_the_quick_benchmark_writes_results_csv_and_table_for_every_planner(quick):
    result = json.loads((quick / "results.json").read_text())
    assert result["planners"] == QUICK_PLANNERS
    assert set(result["summary"]) == set(QUICK_PLANNERS)  # (JSON keys sorted)
    pair = result["pairs"][0]
    assert 25.0 <= pair["straight_m"] <= 45.0 and pair["shortest_m"] >= pair["straight_m"] - 0.5
    with open(quick / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["planner"] for r in rows] == QUICK_PLANNERS  # one pair, every planner
    assert len({r["seed"] for r in rows}) == 1  # the same pedestrians and noise for all
    table = (quick / "table.md").read_text().splitlines()
    assert table[0].startswith("| Method | Success [95% CI] |")
    assert len(table) == 2 + len(QUICK_PLANNERS)
    assert result["config"]["seed"] == 1 and result["worlds"][0]["seed"] > 0  # repeatable


def test_the_benchmark_records_a_run_of_one_planner(quick):
    result = json.loads((quick / "results.json").read_text())
    recordings = result["recordings"]
    assert recordings and set(recordings) <= {"success", "failure"}
    for kind, rec in recordings.items():
        assert (quick / rec["gif"]).stat().st_size > 0 and (quick / rec["mcap"]).exists()
        row = next(r for r in result["runs"] if r["planner"] == "geometric")
        assert rec["outcome"] == row["outcome"]  # the recorded rerun repeats the run
        assert (kind == "success") == row["success"]


def test_the_benchmark_drives_in_a_datasets_test_worlds(tiny_dataset, tmp_path):
    out = tmp_path / "b"
    args = ["navigate", "benchmark", "--data", str(tiny_dataset), "--pairs", "1", "--planner",
            "beeline", "--no-gif", "--route", "none", "--no-gnss", "--set", "distance=[20, 40]",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    result = json.loads((out / "results.json").read_text())
    manifest = json.loads((tiny_dataset / "manifest.json").read_text())
    assert [w["name"] for w in result["worlds"]] == manifest["splits"]["test"]
    assert result["config"]["settings"]["sensor"]["azimuth_resolution_deg"] == 1.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["navigate", "--world", "3"], "one --planner"),
        (["navigate", "benchmark", "--data", "d", "--worlds", "2", "--out", "x"], "not both"),
        (
            ["navigate", "benchmark", "--quick", "--planner", "geometric+gps", "--out", "x"],
            "PLANNER[+route][+gnss]",
        ),
        (
            ["navigate", "--world", "3", "--planner", "beeline", "--goal-latlon", "48,11"],
            "--origin LAT,LON",
        ),
        (
            ["navigate", "--world", "3", "--planner", "beeline", "--route", "nope.csv"],
            "nope.csv: no such file",
        ),
        (["navigate", "benchmark", "--quick", "--planner", "nonesuch", "--out", "x"], "nonesuch"),
    ],
)
def test_user_errors_end_in_one_line(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mtgnav: error:") and message in err and "\n" not in err


def test_one_run_on_a_map_file_writes_its_json_gif_and_mcap(lane, tmp_path):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    out = tmp_path / "run"
    result = navigate_command(str(tmp_path / "lane.yaml"), "beeline", out, (5.0, 6.0, 0.0),
                              (20.0, 6.0), seed=3, settings=settings(), progress=False)  # fmt: skip
    assert result["run"]["outcome"] == "reached" and result["seed"] == 3
    saved = json.loads((out / "run.json").read_text())
    assert saved["run"] == result["run"]
    assert saved["plan_statuses"] == {"ok": result["run"]["n_plans"]}
    assert (out / "run.gif").stat().st_size > 0 and (out / "run.mcap").stat().st_size > 0


def test_navigate_pair_replays_a_benchmark_run_exactly(quick, tmp_path):
    result = json.loads((quick / "results.json").read_text())
    row = next(r for r in result["runs"] if r["planner"] == "geometric")
    out = tmp_path / "pair"
    args = ["navigate", "--pair", "0", "--quick", "--pairs", "1", "--planner", "geometric",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    replay = json.loads((out / "run.json").read_text())
    # same world, pair, pedestrians and noise: the same run (but for the wall-time latency)
    assert without_latency(replay["run"]) == without_latency(row)
    assert (out / "run.gif").stat().st_size > 0 and (out / "run.mcap").stat().st_size > 0
    bad = ["navigate", "--pair", "5", "--quick", "--pairs", "1", "--planner", "geometric"]
    assert main(bad) == 2  # no such pair


def without_latency(row: dict) -> dict:
    """A run row but for its planning latency (wall time, which no two runs share)."""
    return {k: v for k, v in row.items() if not k.startswith("latency")}


def test_the_benchmark_gives_the_same_runs_with_one_worker_or_two(tmp_path):
    csvs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        args = ["navigate", "benchmark", "--quick", "--pairs", "2", "--planner", "library",
                "--planner", "map-oracle", "--workers", str(workers), "--no-gif",
                "--out", str(out)]  # fmt: skip
        assert main(args) == 0
        with open(out / "runs.csv") as f:
            csvs.append([without_latency(r) for r in csv.DictReader(f)])
    assert csvs[0] == csvs[1]
    assert len(csvs[0]) == 4 and {"revisited_share", "contacts_standing"} <= set(csvs[0][0])
