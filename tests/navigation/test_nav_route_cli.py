"""`mtgnav navigate` with a route file, a lat/lon goal and GNSS; benchmark rows with the route."""

import csv
import json

import numpy as np
import pytest
from nav_worlds import settings

from mtgnav.cli import main
from mtgnav.navigation.commands import navigate_command
from mtgnav.planning.route import GeoOrigin, Route
from mtgnav.world.io import save_semantic_map

ORIGIN = "47.3769,8.5417,20"


@pytest.fixture()
def lane_file(lane, tmp_path):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    return str(tmp_path / "lane.yaml")


def test_a_csv_route_is_driven_from_its_first_point_to_its_last(lane_file, tmp_path):
    (tmp_path / "r.csv").write_text("x,y\n5,6\n18,7\n30,6\n")
    out = tmp_path / "run"
    result = navigate_command(lane_file, "beeline", out, seed=1, settings=settings(),
                              progress=False, route=tmp_path / "r.csv")  # fmt: skip
    assert result["start"][:2] == [5.0, 6.0] and result["goal"] == [30.0, 6.0]
    assert result["run"]["outcome"] == "reached" and result["planner"] == "beeline+route"
    assert result["route"]["points"][1] == [18.0, 7.0]
    np.testing.assert_allclose(Route.load(out / "route.csv").points, [[5, 6], [18, 7], [30, 6]])


def test_a_geojson_route_and_a_lat_lon_goal_with_the_maps_origin(lane_file, tmp_path):
    origin = GeoOrigin.parse(ORIGIN)
    Route(np.array([[5.0, 6.0], [20.0, 6.5], [31.0, 6.0]])).to_geojson(tmp_path / "r.geojson",
                                                                       origin)  # fmt: skip
    lat, lon = origin.to_latlon(np.array([31.0, 6.0]))
    out = tmp_path / "run"
    result = navigate_command(lane_file, "beeline", out, start=(5.0, 6.0, 0.0), seed=1,
                              settings=settings(), progress=False, route=tmp_path / "r.geojson",
                              origin=ORIGIN, goal_latlon=(float(lat), float(lon)))  # fmt: skip
    assert result["goal"] == pytest.approx([31.0, 6.0], abs=1e-3)
    assert result["run"]["outcome"] == "reached"
    back = json.loads((out / "route.geojson").read_text())["geometry"]["coordinates"]
    assert back[0] == pytest.approx(json.loads((tmp_path / "r.geojson").read_text())
                                    ["geometry"]["coordinates"][0])  # fmt: skip


def test_gnss_localisation_still_reaches_the_goal_down_the_lane(lane):
    from mtgnav.navigation.benchmark import make_planner
    from mtgnav.navigation.gnss import GnssConfig, GnssLocalisation
    from mtgnav.navigation.loop import navigate

    loc = GnssLocalisation(GnssConfig(bias_std=0.5, noise_std=0.5))
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), None, 0,
                   localisation=loc)  # fmt: skip
    assert run.outcome == "reached" and len(loc.fixes) >= 5 * run.time - 1


def test_the_benchmark_adds_route_and_gnss_rows(tmp_path):
    out = tmp_path / "b"
    args = ["navigate", "benchmark", "--quick", "--pairs", "1", "--planner", "beeline",
            "--route", "degraded", "--gnss", "--no-gif", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["planner"] for r in rows] == ["beeline", "beeline+route", "beeline+route+gnss"]
    assert [r["route_fallback"] for r in rows] == ["", "False", "False"]
    table = (out / "table.md").read_text()
    assert "| straight to the goal + route + gnss | " in table
    result = json.loads((out / "results.json").read_text())
    assert result["summary"]["beeline+route"]["route_fallbacks"] == 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--goal", "1,2", "--goal-latlon", "47,8", "--origin", ORIGIN], "give the goal once"),
        (["--origin", "47.3769"], "expected 'LAT,LON'"),
        (["--goal-latlon", "48.0,8.5", "--origin", "47.3769,8.5417", "--start", "1,1,0"],
         "--goal-latlon: a point lies 69 km from the origin"),
        (["--goal-latlon", "91,8.5", "--origin", "47.3769,8.5417", "--start", "1,1,0"],
         "latitude 91 lies outside [-90, 90]"),
    ],
)  # fmt: skip
def test_navigate_route_errors_are_one_line(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["navigate", "--world", "3", "--planner", "beeline", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mtgnav: error:") and message in err and "\n" not in err
