"""Closed-loop metrics against hand-worked cases."""

import math

import pytest

from mtgnav.navigation.metrics import barn_score, per_km, spl, summarize, wilson


def test_spl_is_the_shortest_over_the_longer_of_shortest_and_driven_on_success():
    assert spl(True, 100.0, 125.0) == pytest.approx(0.8)
    assert spl(True, 100.0, 97.0) == 1.0  # a run that ends 2 m short of the goal: no bonus
    assert spl(False, 100.0, 100.0) == 0.0


def test_barn_score_clips_the_time_between_two_and_eight_optimal_times():
    ot = 50.0
    assert barn_score(True, ot, 60.0) == pytest.approx(0.5)  # faster than 2 OT: clipped
    assert barn_score(True, ot, 200.0) == pytest.approx(0.25)  # 4 OT
    assert barn_score(True, ot, 1000.0) == pytest.approx(0.125)  # beyond 8 OT: clipped
    assert barn_score(False, ot, 60.0) == 0.0


def test_per_km():
    assert per_km(3.0, 1500.0) == pytest.approx(2.0)
    assert math.isnan(per_km(1.0, 0.0))


def row(outcome, distance, shortest, time, nt_road=0.0, nt_grass=0.0, plans=10):
    success = outcome == "reached"
    return {
        "outcome": outcome,
        "success": success,
        "distance_m": distance,
        "shortest_m": shortest,
        "time_s": time,
        "nt_m": nt_road + nt_grass,
        "nt_road_m": nt_road,
        "nt_grass_m": nt_grass,
        "spl": spl(success, shortest, distance),
        "barn": barn_score(success, shortest / 1.5, time),
        "n_plans": plans,
    }


def test_summary_of_two_hand_runs():
    rows = [
        row("reached", 300.0, 250.0, 200.0, nt_grass=6.0, plans=200),
        row("collision", 200.0, 400.0, 150.0, nt_road=4.0, plans=150),
    ]
    s = summarize(rows, [1.0, 2.0, 3.0, 4.0, 10.0])
    assert s["runs"] == 2 and s["success_rate"] == 0.5
    assert s["collisions_per_km"] == pytest.approx(1 / 0.5)  # one collision in 500 m
    assert s["nt_per_km"] == pytest.approx(10.0 / 0.5)
    assert s["nt_per_km_by_class"] == pytest.approx({"grass": 12.0, "road": 8.0})
    assert s["spl"] == pytest.approx((250 / 300 + 0.0) / 2)
    assert s["path_ratio"] == pytest.approx(300 / 250)  # successes only
    assert s["time_to_goal_s"] == 200.0
    assert s["replans_per_run"] == 175.0
    assert s["latency_ms_median"] == 3.0
    assert s["outcomes"] == {"reached": 1, "collision": 1}
    assert s["barn"] == pytest.approx((250 / 1.5 / max(200.0, 2 * 250 / 1.5)) / 2)


def test_wilson_interval_of_36_in_50_and_of_the_extremes():
    lo, hi = wilson(36, 50)
    assert (round(lo, 2), round(hi, 2)) == (0.58, 0.83)
    lo, hi = wilson(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.161, abs=1e-3)  # never a zero-width interval
    lo, hi = wilson(20, 20)
    assert hi == 1.0 and lo == pytest.approx(0.839, abs=1e-3)
    assert wilson(0, 0) == (0.0, 1.0)


def test_events_per_km_count_the_runs_ended_so_and_the_recoveries():
    rows = [
        row("stuck", 400.0, 300.0, 100.0) | {"recoveries": 3},
        row("timeout", 300.0, 300.0, 600.0) | {"recoveries": 1},
        row("off_route", 200.0, 300.0, 80.0) | {"recoveries": 0},
        row("reached", 100.0, 100.0, 80.0) | {"recoveries": 0},
    ]
    s = summarize(rows, [])
    assert s["events_per_km"] == pytest.approx(
        {
            "stuck_per_km": 1.0,
            "timeout_per_km": 1.0,
            "off_route_per_km": 1.0,
            "recoveries_per_km": 4.0,
        }  # fmt: skip
    )
    assert s["successes"] == 1 and s["success_ci95"] == pytest.approx(list(wilson(1, 4)))


def test_standing_contacts_per_km_and_route_fallbacks_are_counted():
    rows = [
        row("reached", 300.0, 250.0, 200.0) | {"contacts_standing": 2, "route_fallback": True},
        row("reached", 100.0, 90.0, 80.0) | {"contacts_standing": 0, "route_fallback": False},
    ]
    s = summarize(rows, [])
    assert s["contacts_standing_per_km"] == pytest.approx(2 / 0.4)
    assert s["route_fallbacks"] == 1
    assert "route_fallbacks" not in summarize([row("reached", 1.0, 1.0, 1.0)], [])


def test_stage_latencies_are_summarised_as_medians_over_runs():
    rows = [
        row("reached", 300.0, 250.0, 200.0)
        | {"latency_model_ms_median": 2.0, "latency_safety_ms_median": 1.0},
        row("timeout", 200.0, 250.0, 300.0)
        | {"latency_model_ms_median": 4.0, "latency_safety_ms_median": math.nan},
        row("reached", 100.0, 90.0, 80.0)
        | {"latency_model_ms_median": 3.0, "latency_safety_ms_median": 5.0},
    ]
    s = summarize(rows, [1.0, 2.0])  # a run without a plan has NaN; it is left out
    assert s["stage_latency_ms"] == {"model": 3.0, "safety": 3.0}
