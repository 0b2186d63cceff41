"""What ``mtgnav navigate`` and ``mtgnav navigate benchmark`` do (the CLI handlers are thin).

``navigate_command``: one run in one world (a campus seed or a map file), written as
``run.json`` (outcome, metrics, seeds, settings), ``run.gif`` and ``run.mcap``.
``benchmark_command``: the benchmark (``navigation.benchmark``) plus GIFs and MCAPs of one
representative success (median SPL) and one failure (of the most frequent kind) of one planner.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from mtgnav._io import atomic_write_json, writable_dir
from mtgnav.config import apply_overrides, from_dict, load_yaml, to_dict
from mtgnav.navigation.benchmark import (
    QUICK_PLANNERS,
    BenchmarkConfig,
    WorldSource,
    _finite,
    dataset_worlds,
    draw_pairs,
    make_planner,
    pin_threads,
    procedural_worlds,
    run_benchmark,
    run_row,
)
from mtgnav.navigation.foxglove import write_mcap
from mtgnav.navigation.loop import NavConfig, NavRun, navigate
from mtgnav.navigation.render import render_gif
from mtgnav.navigation.world import (
    NavigationError,
    NavWorld,
    Pair,
    WorldSettings,
    load_world_map,
    sample_pairs,
)

log = logging.getLogger(__name__)


def _config(cls, path: str | os.PathLike | None, sets: list[str] | None, base=None):
    cfg = load_yaml(cls, path) if path else (base if base is not None else cls())
    return from_dict(cls, apply_overrides(to_dict(cfg), sets or []), where=cls.__name__)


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
) -> dict[str, Any]:
    """One run in a world raised with ``settings`` (default ``WorldSettings()``); without
    ``start`` and ``goal`` a reachable pair 50-150 m apart is drawn from ``seed`` (which also
    seeds the scene, the pedestrians and the noise). Returns what ``run.json`` holds."""
    if (start is None) != (goal is None):
        raise NavigationError("give both --start and --goal, or neither (a pair is then drawn)")
    cfg = _config(NavConfig, config, sets)
    if replan_hz is not None:
        cfg = _with_replan_hz(cfg, replan_hz)
    out_dir = writable_dir(out) if out is not None else None
    settings = settings or WorldSettings()
    nav_world = NavWorld.build(load_world_map(world, settings), settings, seed)
    if start is None:
        pair = sample_pairs(nav_world, 1, (50.0, 150.0), seed)[0]
    else:
        shortest = nav_world.shortest_length(np.asarray(start[:2]), np.asarray(goal))
        pair = Pair(nav_world.map.name, tuple(start), tuple(goal), round(shortest, 3), seed)
    return _drive_one(nav_world, world, planner, pair, cfg, out_dir, progress)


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
) -> dict[str, Any]:
    """One recorded run of ``planner`` on ``pair``; writes run.json, .gif, .mcap to ``out_dir``."""
    run = navigate(nav_world, make_planner(planner, nav_world), pair.start, pair.goal, cfg,
                   pair.seed, shortest=pair.shortest, record=out_dir is not None,
                   progress=progress)  # fmt: skip
    result = {
        **(extra or {}),
        "world": world,
        "planner": planner,
        "start": list(pair.start),
        "goal": list(pair.goal),
        "seed": pair.seed,
        "run": run_row(planner, pair, (extra or {}).get("pair", 0), run, cfg.motion.max_speed),
        "plan_statuses": _statuses(run),
        "config": to_dict(cfg),
    }
    if out_dir is not None:
        atomic_write_json(out_dir / "run.json", _finite(result))
        render_gif(run, nav_world, pair.goal, out_dir / "run.gif", title=planner)
        write_mcap(run, nav_world, pair.goal, out_dir / "run.mcap")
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
) -> dict[str, Any]:
    """Rerun pair ``index`` of the benchmark given by the same ``--worlds`` / ``--data``,
    ``--pairs``, ``--seed``, config and overrides: the same world, start, goal, run seed
    (pedestrians, noise) and thread pinning, so the run repeats the benchmark's exactly."""
    cfg, sources = _benchmark_setup(data, worlds, pairs, False, seed, replan_hz, config, sets)
    drawn = draw_pairs(sources, cfg)
    if not 0 <= index < len(drawn):
        raise NavigationError(f"--pair {index}: the benchmark has pairs 0 .. {len(drawn) - 1}")
    source, pair = drawn[index]
    pin_threads()
    nav_world = NavWorld.build(source.load(cfg.settings), cfg.settings, source.seed)
    out_dir = writable_dir(out) if out is not None else None
    extra = {"pair": index, "benchmark_seed": cfg.seed}
    return _drive_one(nav_world, source.name, planner, pair, cfg.nav, out_dir, progress, extra)


def _benchmark_setup(
    data, worlds, pairs, quick, seed, replan_hz, config, sets
) -> tuple[BenchmarkConfig, list[WorldSource]]:
    """The benchmark's config and worlds from the CLI's choices."""
    if (data is None) == (worlds is None) and not quick:
        raise NavigationError("give one of --data DIR (its test worlds) or --worlds N")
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
        sources = procedural_worlds(1 if quick and worlds is None else worlds, cfg.seed)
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
) -> dict[str, Any]:
    """The benchmark of ``navigation.benchmark`` with the CLI's choices; see the module doc."""
    cfg, sources = _benchmark_setup(data, worlds, pairs, quick, seed, replan_hz, config, sets)
    planners = planners or (QUICK_PLANNERS if quick else None)
    if not planners:
        from mtgnav.navigation.benchmark import DEFAULT_PLANNERS

        planners = DEFAULT_PLANNERS
    out = writable_dir(out)
    result = run_benchmark(planners, sources, cfg, out, workers=workers, progress=progress)
    if gifs:
        who = gif_planner or ("mtg" if "mtg" in planners else planners[0])
        if who not in planners:
            raise NavigationError(f"--gif-planner {who!r} is not among the planners {planners}")
        result["recordings"] = record_examples(result, who, sources, cfg, out)
        atomic_write_json(out / "results.json", _finite(result))
    return result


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
        world = NavWorld.build(source.load(cfg.settings), cfg.settings, source.seed)
        run = navigate(world, make_planner(planner, world), tuple(p["start"]), tuple(p["goal"]),
                       cfg.nav, p["seed"], shortest=p["shortest_m"], record=True)  # fmt: skip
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
