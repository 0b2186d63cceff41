"""The benchmark's rows (planners with a route and GNSS) and its table."""

import pytest

from mtgnav.navigation.benchmark import (
    DEFAULT_PLANNERS,
    benchmark_rows,
    markdown_table,
    parse_row,
    row_label,
)
from mtgnav.navigation.metrics import summarize
from mtgnav.navigation.world import NavigationError


def test_the_default_rows_and_every_planner_without_and_with_the_route_and_mtg_on_gnss():
    assert benchmark_rows(DEFAULT_PLANNERS, route=False, gnss=False) == DEFAULT_PLANNERS
    rows = benchmark_rows(DEFAULT_PLANNERS, route=True, gnss=True)
    assert DEFAULT_PLANNERS == ["mtg", "mtg+route", "geometric", "library", "map-oracle"]
    assert rows == [*DEFAULT_PLANNERS, "geometric+route", "library+route", "map-oracle+route",
                    "mtg+route+gnss"]  # fmt: skip
    assert benchmark_rows(["geometric"], route=False, gnss=True) == ["geometric", "geometric+gnss"]
    assert benchmark_rows(["mtg", "mtg+route"], route=True, gnss=False) == ["mtg", "mtg+route"]


def test_a_row_name_is_a_planner_and_its_options():
    assert parse_row("mtg+route+gnss") == ("mtg", frozenset({"route", "gnss"}))
    assert parse_row("runs/ckpt") == ("runs/ckpt", frozenset())
    assert row_label("mtg+gnss+route") == "MTG + route + gnss"
    for bad in ("mtg+gps", "mtg+route+route", "+route"):
        with pytest.raises(NavigationError, match="PLANNER"):
            parse_row(bad)


def test_the_table_shows_success_with_its_wilson_interval_and_counts():
    rows = [{"outcome": "reached" if i < 36 else "stuck", "success": i < 36, "distance_m": 100.0,
             "shortest_m": 90.0, "time_s": 80.0, "nt_m": 0.0, "nt_road_m": 0.0,
             "nt_grass_m": 0.0, "nt_curb_m": 0.0, "spl": 0.9, "barn": 0.2, "n_plans": 50}
            for i in range(50)]  # fmt: skip
    table = markdown_table({"mtg+route": summarize(rows, [])}).splitlines()
    assert table[2].startswith(
        "| MTG + route | 0.72 [0.58, 0.83] (36/50) | 0.0 | 2.8 / N/A / 0.0 / 0.0 "
    )
    assert len(table[0].split("|")) == len(table[2].split("|"))


def test_a_run_row_counts_the_recoveries_begun(room):
    """Walled in, the robot recovers once (turning in steps all the way round), then gives up."""
    from mtgnav.navigation import navigate
    from mtgnav.navigation.benchmark import make_planner, run_row
    from mtgnav.navigation.world import Pair

    run = navigate(room, make_planner("beeline", room), (6.0, 6.0, 0.0), (6.0, 20.0), None, 0,
                   shortest=20.0)  # fmt: skip
    pair = Pair("room", (6.0, 6.0, 0.0), (6.0, 20.0), 20.0, 0)
    row = run_row("beeline", pair, 0, run, 1.5)
    assert run.outcome == "stuck" and len(run.plans) > 2
    assert row["recoveries"] == 1


def test_a_planner_that_reads_the_evaluation_frame_is_refused_by_name():
    from mtgnav.navigation.benchmark import privileged

    assert privileged("map-oracle") and privileged("beeline")
    assert not privileged("straight") and not privileged("runs/x/checkpoints/best")
    with pytest.raises(NavigationError, match="'oracle' reads the evaluation frame.*map-oracle"):
        privileged("oracle")
