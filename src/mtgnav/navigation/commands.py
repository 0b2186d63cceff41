"""What ``mtgnav navigate`` and ``mtgnav navigate benchmark`` do (the CLI handlers are thin).

``navigate_command``: one run in one world (a campus seed or a map file), written as
``run.json`` (outcome, metrics, seeds, settings), ``run.gif`` and ``run.mcap``.
``benchmark_command``: the benchmark (``navigation.benchmark``) plus GIFs and MCAPs of one
representative success (median SPL) and one failure (of the most frequent kind) of one planner.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mtgnav._io import atomic_write_json, claim_outputs, removed_on_error, writable_dir
from mtgnav.config import apply_overrides, from_dict, load_yaml, to_dict
from mtgnav.navigation.benchmark import (
    DEFAULT_PLANNERS,
    QUICK_PLANNERS,
    BenchmarkConfig,
    WorldSource,
    _finite,
    benchmark_rows,
    check_workers,
    dataset_worlds,
    draw_pairs,
    drive_row,
    make_planner,
    pair_route,
    parse_row,
    pin_threads,
    privileged,
    procedural_worlds,
    run_benchmark,
    run_row,
)
from mtgnav.navigation.benchmark import _world as bench_world
from mtgnav.navigation.foxglove import LiveView, write_mcap
from mtgnav.navigation.gnss import GnssConfig, GnssLocalisation
from mtgnav.navigation.loop import NavConfig, NavRun, navigate
from mtgnav.navigation.render import render_gif
from mtgnav.navigation.routes import DegradeConfig, walkway_graph
from mtgnav.navigation.world import (
    NavigationError,
    NavWorld,
    Pair,
    WorldSettings,
    load_world_map,
    sample_pairs,
)
from mtgnav.planning.route import GeoOrigin, Route

log = logging.getLogger(__name__)

DEFAULT_WORLDS = 10  # fresh campuses of the default benchmark (budget: docs/navigation.md)


def _config(cls, path: str | os.PathLike | None, sets: list[str] | None, base=None):
    cfg = load_yaml(cls, path) if path else (base if base is not None else cls())
    return from_dict(cls, apply_overrides(to_dict(cfg), sets or []), where=cls.__name__)


# What each command writes into its --out folder: an earlier run's files, which are refused
# unless --overwrite (which removes them first).
NAVIGATE_OUTPUTS = ("run.json", "run.gif", "run.mcap", "route.csv", "route.geojson")
BENCHMARK_OUTPUTS = ("results.json", "runs.csv", "table.md") + tuple(
    f"*-{kind}.{ext}" for kind in ("success", "failure") for ext in ("gif", "mcap")
)  # the recordings are <planner>-success.gif ... (see record_examples)


def navigate_command(
    world: str,
    planner: str,
    out: str | os.PathLike | None,
    start: tuple[float, float, float] | None = None,
    goal: tuple[float, float] | None = None,
    replan_hz: float | None = None,
    seed: int = 0,
    config: str | os.PathLike | None = None,
    sets: list[str] | None = None,
    progress: bool = True,
    settings: WorldSettings | None = None,
    route: str | os.PathLike | None = None,
    origin: str | None = None,
    goal_latlon: tuple[float, float] | None = None,
    gnss: bool = False,
    overwrite: bool = False,
    live: int | None = None,
) -> dict[str, Any]:
    """One run in a world raised with ``settings`` (default ``WorldSettings()``); without
    ``start`` and ``goal`` a reachable pair 50-150 m apart is drawn from ``seed`` (which also
    seeds the scene, the pedestrians and the noise). Returns what ``run.json`` holds.

    ``route``: a route file (GeoJSON in lon/lat with ``origin`` "LAT,LON[,YAW_DEG]", or a CSV
    of map-frame x,y; without a start and goal the run drives from its first point, facing the
    second, to its last) or ``"degraded"`` (the benchmark's degraded walkway route for the
    pair, seeded by its seed). ``goal_latlon`` gives the goal in lat/lon (needs ``origin``);
    ``gnss``: the robot knows its pose from GNSS fused with odometry, not exactly.

    Earlier outputs in ``out`` are refused unless ``overwrite`` (which removes them first); a
    failed write (a full disk) leaves none of them. ``live``: serve the run to Foxglove on this
    localhost port while it drives (``foxglove.LiveView``; 0: any free port).
    """
    geo = GeoOrigin.parse(origin) if origin is not None else None
    if goal_latlon is not None:
        if goal is not None:
            raise NavigationError("give the goal once: --goal X,Y or --goal-latlon LAT,LON")
        if geo is None:
            raise NavigationError("--goal-latlon needs the map's origin: --origin LAT,LON")
        goal = tuple(float(v) for v in geo.to_map(*goal_latlon, where="--goal-latlon"))
    route_file = None
    if route is not None and str(route) != "degraded":
        route_file = Route.load(route, geo)
        if start is None and goal is None:
            p0, p1 = route_file.points[0], route_file.points[1]
            start = (float(p0[0]), float(p0[1]), math.atan2(p1[1] - p0[1], p1[0] - p0[0]))
            goal = (float(route_file.points[-1, 0]), float(route_file.points[-1, 1]))
    if (start is None) != (goal is None):
        raise NavigationError("give both --start and --goal, or neither (a pair is then drawn)")
    cfg = _config(NavConfig, config, sets)
    if replan_hz is not None:
        cfg = _with_replan_hz(cfg, replan_hz)
    radius = cfg.navigator.goal_radius
    if start is not None and math.dist(start[:2], goal) <= radius:
        raise NavigationError(
            f"--goal {goal[0]:g},{goal[1]:g} is within the goal radius ({radius:g} m) "
            f"of --start {start[0]:g},{start[1]:g}: the run would end before it starts; "
            "choose a goal farther away"
        )
    if out is not None:
        claim_outputs(out, NAVIGATE_OUTPUTS, overwrite)
    settings = settings or WorldSettings()
    nav_world = NavWorld.build(load_world_map(world, settings), settings, seed)
    out_dir = writable_dir(out) if out is not None else None
    if start is None:
        pair = sample_pairs(nav_world, 1, (50.0, 150.0), seed)[0]
    else:
        shortest = nav_world.shortest_length(np.asarray(start[:2]), np.asarray(goal))
        pair = Pair(nav_world.map.name, tuple(start), tuple(goal), round(shortest, 3), seed)
    options = frozenset({"gnss"} if gnss else set())
    if route is not None:
        options |= {"route"}
    return _drive_one(nav_world, world, planner, pair, cfg, out_dir, progress,
                      options=options, route=route_file, geo=geo, live=live)  # fmt: skip


def _with_replan_hz(cfg: NavConfig, replan_hz: float) -> NavConfig:
    data = to_dict(cfg)
    data["navigator"]["replan_hz"] = replan_hz
    return from_dict(NavConfig, data, where="--replan-hz")


def _drive_one(
    nav_world: NavWorld,
    world: str,
    planner: str,
    pair: Pair,
    cfg: NavConfig,
    out_dir: Path | None,
    progress: bool,
    extra: dict[str, Any] | None = None,
    options: frozenset[str] = frozenset(),
    route: Route | None = None,
    geo: GeoOrigin | None = None,
    degrade: DegradeConfig | None = None,
    gnss: GnssConfig | None = None,
    live: int | None = None,
) -> dict[str, Any]:
    """One recorded run of ``planner`` on ``pair``; writes run.json, .gif, .mcap to ``out_dir``.

    ``options`` (a benchmark row's): "route" follows ``route``, or the pair's degraded route
    (``degrade``) when None; "gnss" localises with GNSS and odometry (``gnss``). ``live``: a
    localhost port to serve the run on to Foxglove as it drives.
    """
    fallback = None
    if "route" in options and route is None:
        route, fallback = pair_route(walkway_graph(nav_world), pair, degrade or DegradeConfig())
    localisation = GnssLocalisation(gnss) if "gnss" in options else None
    loaded = make_planner(planner, nav_world)
    with contextlib.ExitStack() as stack:
        view = None
        if live is not None:
            view = stack.enter_context(LiveView(nav_world, pair.goal, port=live))
            print(f"serving the run live on ws://127.0.0.1:{view.port} (Foxglove: Open "
                  "connection)", file=sys.stderr, flush=True)  # fmt: skip
        run = navigate(nav_world, loaded, pair.start, pair.goal, cfg, pair.seed,
                       shortest=pair.shortest, record=out_dir is not None, progress=progress,
                       route=route, localisation=localisation, listener=view)  # fmt: skip
    name = "+".join([planner, *sorted(options)])
    result = {
        **(extra or {}),
        "world": world,
        "planner": name,
        "start": list(pair.start),
        "goal": list(pair.goal),
        "seed": pair.seed,
        "run": run_row(name, pair, (extra or {}).get("pair", 0), run, cfg.motion.max_speed),
        "plan_statuses": _statuses(run),
        "config": to_dict(cfg),
        "gnss": "gnss" in options,
    }
    if route is not None:
        result["route"] = {"points": route.points.round(3).tolist(),
                           "straight_line_fallback": fallback}  # fmt: skip
    if out_dir is not None:
        with removed_on_error(out_dir, NAVIGATE_OUTPUTS):
            if route is not None:
                route.to_csv(out_dir / "route.csv")
                if geo is not None:
                    route.to_geojson(out_dir / "route.geojson", geo)
            render_gif(run, nav_world, pair.goal, out_dir / "run.gif", title=name)
            write_mcap(run, nav_world, pair.goal, out_dir / "run.mcap")
            atomic_write_json(out_dir / "run.json", _finite(result))
    return result


def replay_pair_command(
    index: int,
    planner: str,
    out: str | os.PathLike | None,
    worlds: int | None = None,
    pairs: int | None = None,
    seed: int | None = None,
    data: str | os.PathLike | None = None,
    config: str | os.PathLike | None = None,
    sets: list[str] | None = None,
    replan_hz: float | None = None,
    progress: bool = True,
    quick: bool = False,
    overwrite: bool = False,
    live: int | None = None,
) -> dict[str, Any]:
    """Rerun pair ``index`` of the benchmark given by the same ``--worlds`` / ``--data`` /
    ``--quick``, ``--pairs``, ``--seed``, config and overrides: the same world, start, goal,
    run seed (pedestrians, noise) and thread pinning, so the run repeats the benchmark's
    exactly. ``planner`` is a benchmark row ("mtg+route+gnss": its degraded route and GNSS too).
    Earlier outputs in ``out`` are refused unless ``overwrite``; ``live``: a localhost port to
    serve the run on to Foxglove as it drives."""
    base, options = parse_row(planner)
    cfg, sources = _benchmark_setup(data, worlds, pairs, quick, seed, replan_hz, config, sets)
    if quick:
        cfg = _quick_sensor(cfg, [base])
    if out is not None:
        claim_outputs(out, NAVIGATE_OUTPUTS, overwrite)
    drawn = draw_pairs(sources, cfg)
    if not 0 <= index < len(drawn):
        raise NavigationError(f"--pair {index}: the benchmark has pairs 0 .. {len(drawn) - 1}")
    source, pair = drawn[index]
    pin_threads()
    nav_world = NavWorld.build(source.load(cfg.settings), cfg.settings, source.seed)
    out_dir = writable_dir(out) if out is not None else None
    extra = {"pair": index, "benchmark_seed": cfg.seed}
    return _drive_one(nav_world, source.name, base, pair, cfg.nav, out_dir, progress, extra,
                      options, degrade=cfg.degrade, gnss=cfg.gnss, live=live)  # fmt: skip


def _benchmark_setup(
    data, worlds, pairs, quick, seed, replan_hz, config, sets
) -> tuple[BenchmarkConfig, list[WorldSource]]:
    """The benchmark's config and worlds from the CLI's choices."""
    if data is not None and worlds is not None:
        raise NavigationError("give one of --data DIR (its test worlds) or --worlds N, not both")
    if data is not None and quick:
        raise NavigationError("--quick drives in its own small world; leave out --data")
    base = BenchmarkConfig.quick() if quick else BenchmarkConfig()
    sources: list[WorldSource]
    if data is not None:
        sources, settings = dataset_worlds(data)
        base = BenchmarkConfig(settings=settings)
    cfg = _config(BenchmarkConfig, config, sets, base)
    changes: dict[str, Any] = {}
    if pairs is not None:
        changes["pairs"] = pairs
    if seed is not None:
        changes["seed"] = seed
    if replan_hz is not None:
        changes["nav"] = to_dict(_with_replan_hz(cfg.nav, replan_hz))
    cfg = from_dict(BenchmarkConfig, to_dict(cfg) | changes, where="navigate benchmark")
    if data is None:
        n = worlds if worlds is not None else (1 if quick else DEFAULT_WORLDS)
        sources = procedural_worlds(n, cfg.seed)
    return cfg, sources


def _statuses(run: NavRun) -> dict[str, int]:
    counts: dict[str, int] = {}
    for p in run.plans:
        counts[p.status] = counts.get(p.status, 0) + 1
    return counts


def benchmark_command(
    planners: list[str] | None,
    out: str | os.PathLike,
    data: str | os.PathLike | None = None,
    worlds: int | None = None,
    pairs: int | None = None,
    quick: bool = False,
    seed: int | None = None,
    workers: int = 1,
    replan_hz: float | None = None,
    config: str | os.PathLike | None = None,
    sets: list[str] | None = None,
    gif_planner: str | None = None,
    gifs: bool = True,
    progress: bool = True,
    route: str | None = None,
    gnss: bool | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """The benchmark of ``navigation.benchmark`` with the CLI's choices; see the module doc.

    Without ``data`` or ``worlds``: ``DEFAULT_WORLDS`` fresh campuses. ``route``: "degraded"
    (every planner also with the degraded route) or "none" (the default: the default rows
    carry their own, "mtg+route"); ``gnss``: a row of the first planner (with the route) on
    GNSS (default off). Planners may carry the options themselves ("mtg+route+gnss").
    Earlier outputs in ``out`` are refused unless ``overwrite`` (which removes them first); a
    failed write (a full disk) leaves none of them. ``quick`` with a learned planner drives
    with that planner's lidar (the quick 1-degree lidar fits no shipped model).
    """
    check_workers(workers)
    if route not in (None, "degraded", "none"):
        raise NavigationError(f"--route {route!r}: the benchmark's routes are 'degraded' or 'none'")
    cfg, sources = _benchmark_setup(data, worlds, pairs, quick, seed, replan_hz, config, sets)
    planners = planners or (QUICK_PLANNERS if quick else DEFAULT_PLANNERS)
    for name in planners:
        parse_row(name)
    with_route = (route or "none") == "degraded"
    rows = benchmark_rows(planners, with_route, bool(gnss))
    who = gif_planner or ("mtg" if "mtg" in rows else rows[0])
    if gifs and who not in rows:
        raise NavigationError(f"--gif-planner {who!r} is not among the rows {rows}")
    if quick:
        cfg = _quick_sensor(cfg, [parse_row(r)[0] for r in rows])
    out = writable_dir(claim_outputs(out, BENCHMARK_OUTPUTS, overwrite))
    with removed_on_error(out, BENCHMARK_OUTPUTS):
        result = run_benchmark(rows, sources, cfg, out, workers=workers, progress=progress)
        if gifs:
            result["recordings"] = record_examples(result, who, sources, cfg, out)
            atomic_write_json(out / "results.json", _finite(result))
    return result


def _quick_sensor(cfg: BenchmarkConfig, planners: list[str]) -> BenchmarkConfig:
    """``cfg`` with the lidar of the first planner among ``planners`` that cannot read its
    lidar (a learned model reads only the beam layout it was trained on), or unchanged when
    all can (the classical peers)."""
    from mtgnav.errors import MtgnavError
    from mtgnav.planning import Planner

    for name in planners:
        if privileged(name):
            continue
        try:
            Planner(name, sensor=cfg.settings.sensor, task=cfg.settings.task)
            continue
        except MtgnavError:
            pass
        try:
            own = Planner(name, task=cfg.settings.task).sensor
        except MtgnavError:  # a bad name: make_planner names it
            continue
        return dataclasses.replace(cfg, settings=dataclasses.replace(cfg.settings, sensor=own))
    return cfg


def pick_examples(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """A representative success (the median SPL among successes) and failure (the first of
    the most frequent failure outcome) among one planner's run rows."""
    won = sorted((r for r in rows if r["success"]), key=lambda r: (r["spl"], r["pair"]))
    lost = [r for r in rows if not r["success"]]
    picks = {}
    if won:
        picks["success"] = won[(len(won) - 1) // 2]
    if lost:
        kinds = [r["outcome"] for r in lost]
        common = max(sorted(set(kinds)), key=kinds.count)
        picks["failure"] = next(r for r in lost if r["outcome"] == common)
    return picks


def record_examples(
    result: dict[str, Any],
    planner: str,
    sources: list[WorldSource],
    cfg: BenchmarkConfig,
    out: Path,
) -> dict[str, Any]:
    """Rerun the picked runs of ``planner`` recorded (they repeat exactly: every random draw
    is seeded) and write ``<planner>-<kind>.gif`` / ``.mcap`` into ``out``."""
    rows = [r for r in result["runs"] if r["planner"] == planner]
    by_name = {s.name: s for s in sources}
    written = {}
    for kind, row in pick_examples(rows).items():
        p = result["pairs"][row["pair"]]
        source = by_name[p["world"]]
        pair = Pair(p["world"], tuple(p["start"]), tuple(p["goal"]), p["shortest_m"], p["seed"])
        run, _ = drive_row(planner, source, cfg, pair, record=True)
        world = bench_world(source, cfg.settings)
        if run.outcome != row["outcome"] or not math.isclose(
            run.distance, row["distance_m"], abs_tol=0.01
        ):
            log.warning(
                "the recorded rerun of %s on pair %d ended %s after %.1f m, the benchmark run %s "
                "after %.1f m", planner, row["pair"], run.outcome, run.distance, row["outcome"],
                row["distance_m"],
            )  # fmt: skip
        title = f"{planner}, pair {row['pair']} ({p['world']})"
        stem = out / f"{planner.replace('/', '_')}-{kind}"
        render_gif(run, world, tuple(p["goal"]), stem.with_suffix(".gif"), title=title)
        write_mcap(run, world, tuple(p["goal"]), stem.with_suffix(".mcap"))
        written[kind] = {"pair": row["pair"], "outcome": run.outcome,
                         "gif": stem.with_suffix(".gif").name,
                         "mcap": stem.with_suffix(".mcap").name}  # fmt: skip
    return written
