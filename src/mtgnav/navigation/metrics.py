"""Closed-loop metrics: per run (SPL, the BARN score) and per planner over a benchmark.

- **Success rate**: share of runs that reach the goal, with its Wilson score 95% interval
  (Wilson 1927: well behaved for small samples and rates near 0 or 1, unlike the normal
  approximation).
- **Events per km** (how field trials report failures, e.g. the MTG authors' real-robot run:
  about 72 per km; NoMaD about 60): runs ended stuck, by the time limit and off the walkways,
  and recoveries begun (every path blocked: turning in place to find a way), each per km driven.
- **Collisions per km**: runs ended by a solid obstacle or a pedestrian, per km driven (all
  runs of the planner pooled; a collision ends a run, so this counts first contacts).
- **Non-traversable distance per km**: metres driven on ground the profile may not cross per km
  driven, in total and by class (road, grass, curb, other).
- **SPL** (success weighted by path length, Anderson et al. 2018): success x shortest /
  max(shortest, driven), the shortest being the traversable path on the full map; averaged
  over runs. **Path ratio**: driven / shortest over the successful runs.
- **Time to goal**: median over the successful runs [s].
- **Replans**: planning calls per run (mean) and their latency (median and p90 over every
  call, wall time of ``Planner.plan``) [ms].
- **Revisited share**: the share of the distance driven over ground already visited (mean
  over runs); **contacts while standing**: pedestrians walking into the robot at rest (sum).
- **BARN score** (the BARN challenge's navigation metric): success x OT / clip(AT, 2 OT, 8 OT),
  OT = shortest / max speed, AT the time taken; at most 0.5; averaged over runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

COLLISION_OUTCOMES = ("collision", "pedestrian")
EVENT_OUTCOMES = {"stuck": "stuck", "timeout": "timeout", "off_route": "off_route"}


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a success rate ``successes / n`` (z = 1.96:
    95%); (0, 1) for no runs."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def spl(success: bool, shortest: float, driven: float) -> float:
    """Success weighted by path length: success * shortest / max(shortest, driven)."""
    if not success:
        return 0.0
    return float(shortest / max(shortest, driven)) if shortest > 0 else 1.0


def barn_score(
    success: bool, optimal_time: float, actual_time: float, clip: tuple[float, float] = (2.0, 8.0)
) -> float:
    """The BARN challenge's metric: success * OT / clip(AT, clip[0] * OT, clip[1] * OT)."""
    if not success or optimal_time <= 0:
        return 0.0
    lo, hi = clip[0] * optimal_time, clip[1] * optimal_time
    return float(optimal_time / min(max(actual_time, lo), hi))


def per_km(amount: float, distance_m: float) -> float:
    """``amount`` per kilometre of ``distance_m`` metres (NaN for no distance)."""
    return float(amount / (distance_m / 1000.0)) if distance_m > 0 else math.nan


def summarize(rows: Sequence[dict[str, Any]], latencies: Sequence[float]) -> dict[str, Any]:
    """Per-planner metrics (module docstring) of its run rows and all its planning latencies.

    A row holds: outcome, success, distance_m, shortest_m, time_s, nt_m, nt_<class>_m for the
    classes, spl, barn, n_plans; optionally recoveries (count), revisited_share,
    contacts_standing (count), route_fallback (the route was the straight line) and
    latency_<stage>_ms_median (the plans' median wall time per stage).
    """
    n = len(rows)
    if n == 0:
        raise ValueError("summarize needs at least one run")
    km = sum(r["distance_m"] for r in rows)
    won = [r for r in rows if r["success"]]
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    classes = sorted(k[3:-2] for k in rows[0] if k.startswith("nt_") and k != "nt_m")
    lat = np.asarray(latencies, dtype=np.float64)
    events = {f"{k}_per_km": per_km(outcomes.get(o, 0), km) for k, o in EVENT_OUTCOMES.items()}
    extra: dict[str, Any] = {}
    if "recoveries" in rows[0]:
        events["recoveries_per_km"] = per_km(sum(r["recoveries"] for r in rows), km)
    if "contacts_standing" in rows[0]:
        extra["contacts_standing_per_km"] = per_km(sum(r["contacts_standing"] for r in rows), km)
    stages = [k for k in rows[0] if k.startswith("latency_") and k != "latency_ms_median"]
    if stages:  # latency_<stage>_ms_median: the median over runs of each run's median
        finite = {k: [r[k] for r in rows if math.isfinite(r[k])] for k in stages}
        extra["stage_latency_ms"] = {
            k[len("latency_") : -len("_ms_median")]: float(np.median(v)) if v else math.nan
            for k, v in finite.items()
        }
    if any(r.get("route_fallback") not in (None, "") for r in rows):
        extra["route_fallbacks"] = sum(r["route_fallback"] is True for r in rows)
    return {
        "runs": n,
        "successes": len(won),
        "success_rate": len(won) / n,
        "success_ci95": list(wilson(len(won), n)),
        "events_per_km": events,
        **extra,
        "collisions_per_km": per_km(sum(outcomes.get(o, 0) for o in COLLISION_OUTCOMES), km),
        "nt_per_km": per_km(sum(r["nt_m"] for r in rows), km),
        "nt_per_km_by_class": {c: per_km(sum(r[f"nt_{c}_m"] for r in rows), km) for c in classes},
        "spl": float(np.mean([r["spl"] for r in rows])),
        "path_ratio": float(np.mean([r["distance_m"] / r["shortest_m"] for r in won]))
        if won
        else math.nan,
        "time_to_goal_s": float(np.median([r["time_s"] for r in won])) if won else math.nan,
        "replans_per_run": float(np.mean([r["n_plans"] for r in rows])),
        "latency_ms_median": float(np.median(lat)) if len(lat) else math.nan,
        "latency_ms_p90": float(np.percentile(lat, 90)) if len(lat) else math.nan,
        "barn": float(np.mean([r["barn"] for r in rows])),
        "revisited_share": float(np.mean([r.get("revisited_share", 0.0) for r in rows])),
        "contacts_standing": int(sum(r.get("contacts_standing", 0) for r in rows)),
        "distance_km": km / 1000.0,
        "outcomes": outcomes,
    }
