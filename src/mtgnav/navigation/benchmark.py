"""The closed-loop benchmark: every planner drives the same start/goal pairs in held-out worlds.

Worlds are a dataset's test split (``--data``: its maps and settings from the manifest and
shards) or fresh procedural campuses (``--worlds N``: world i is seeded
``seeds.world_seed(seed, i, "navigation")``, a purpose of its own, so no benchmark seed meets
the worlds of a dataset of any seed). Pairs are drawn per world (``world.sample_pairs``) from the
benchmark seed; each pair carries the seed of its run (pedestrians, sensor and motion noise),
the same for every planner. Each pair runs all planners in one worker process, each planner
reset to a fresh state (its own random stream restarts), so results do not depend on the
number of workers or their order. Learned planners run with one torch and one numba thread
(``pin_threads``) in-process and in workers alike; a worker loads each learned generator once
and ``Planner.reset`` restarts it for every run.

Writes ``results.json`` (config, seeds, pairs, per-planner summary, every run),
``runs.csv`` (one row per run) and ``table.md``.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import multiprocessing as mp
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import mtgnav
from mtgnav._io import atomic_write_json, atomic_write_text, writable_dir
from mtgnav.config import ConfigError, to_dict
from mtgnav.generators import registry
from mtgnav.generators.api import make_generator
from mtgnav.navigation.gnss import GnssConfig, GnssLocalisation
from mtgnav.navigation.loop import NT_CLASSES, NavConfig, NavRun, navigate
from mtgnav.navigation.metrics import barn_score, spl, summarize
from mtgnav.navigation.routes import DegradeConfig, WalkwayGraph, degraded_route, walkway_graph
from mtgnav.navigation.world import (
    NavigationError,
    NavWorld,
    Pair,
    WorldSettings,
    load_world_map,
    sample_pairs,
)
from mtgnav.planning import Planner, PlannerConfig, SafetyConfig
from mtgnav.planning.navigator import Navigator
from mtgnav.planning.route import Route
from mtgnav.seeds import world_seed
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig
from mtgnav.world.grid import SemanticMap

log = logging.getLogger(__name__)

# the default rows (50 pairs in about 26 min on 2 cores: docs/navigation.md); every planner with
# the route and a GNSS row: --route degraded --gnss
DEFAULT_PLANNERS = registry.navigation_rows()
QUICK_PLANNERS = registry.names("quick")
ROW_OPTIONS = ("route", "gnss")  # a row "mtg+route+gnss": MTG with the degraded route and GNSS


PLAN_STAGES = ("binning", "model", "safety", "choice")  # reported per run (runs.csv)

# Bounds of the benchmark's counts (command line or config), checked before any world is built.
MAX_PAIRS = 100_000
MAX_WORLDS = 10_000
MAX_WORKERS = 256


def parse_row(name: str) -> tuple[str, frozenset[str]]:
    """A benchmark row's planner and options: ``"mtg+route+gnss"`` -> ("mtg", {route, gnss})."""
    planner, *options = name.split("+")
    bad = [o for o in options if o not in ROW_OPTIONS]
    if not planner or bad or len(set(options)) != len(options):
        raise NavigationError(
            f"--planner {name!r}: a row is PLANNER[+route][+gnss] (options {list(ROW_OPTIONS)})"
        )
    return planner, frozenset(options)


def row_label(name: str) -> str:
    """The table's label of a row: the planner's label and its options."""
    planner, options = parse_row(name)
    return " + ".join([registry.label(planner), *(o for o in ROW_OPTIONS if o in options)])


def benchmark_rows(planners: list[str], route: bool, gnss: bool) -> list[str]:
    """The rows of a benchmark: every planner as given, with ``route`` each also with the
    degraded route, with ``gnss`` the first planner (with the route if ``route``) on GNSS."""
    rows = list(planners)
    if route:
        rows += [f"{p}+route" for p in planners if "route" not in parse_row(p)[1]]
    if gnss and planners:
        base = parse_row(planners[0])[0]
        rows.append(f"{base}+route+gnss" if route else f"{base}+gnss")
    out: list[str] = []
    for r in rows:
        if r not in out:
            out.append(r)
    return out


@dataclass
class BenchmarkConfig:
    """What the benchmark drives (lengths [m]); the worlds' settings are ``settings``."""

    settings: WorldSettings = field(default_factory=WorldSettings)
    nav: NavConfig = field(default_factory=NavConfig)
    degrade: DegradeConfig = field(default_factory=DegradeConfig)  # the rows with a route
    gnss: GnssConfig = field(default_factory=GnssConfig)  # the rows on GNSS
    pairs: int = 50  # in all, spread evenly over the worlds (budget: docs/navigation.md)
    distance: tuple[float, float] = (50.0, 300.0)  # straight-line start-goal distance
    seed: int = 1

    def __post_init__(self) -> None:
        if self.pairs < 1:
            raise ConfigError(f"BenchmarkConfig.pairs must be >= 1, got {self.pairs}")
        if self.pairs > MAX_PAIRS:
            raise ConfigError(
                f"BenchmarkConfig.pairs {self.pairs:,} exceeds the bound {MAX_PAIRS:,}"
            )
        lo, hi = self.distance
        if not 0 < lo <= hi:
            raise ConfigError(f"BenchmarkConfig.distance needs 0 < low <= high, got {lo, hi}")

    @classmethod
    def quick(cls) -> BenchmarkConfig:
        """The test suite's benchmark: one 80 m campus, a 1-degree lidar, 2 short pairs."""
        settings = WorldSettings(
            campus=CampusConfig(size_m=(80.0, 80.0)), sensor=SensorSpec(azimuth_resolution_deg=1.0)
        )
        return cls(settings=settings, pairs=2, distance=(25.0, 45.0))


@dataclass(frozen=True)
class WorldSource:
    """Where a benchmark world comes from: a procedural seed or a dataset shard."""

    name: str
    seed: int
    shard: str | None = None

    def load(self, settings: WorldSettings) -> SemanticMap:
        if self.shard is None:
            m = load_world_map(str(self.seed), settings)
        else:
            from mtgnav.data.format import read_shard

            m = read_shard(Path(self.shard)).world
        m.name = self.name
        return m


def dataset_worlds(root: str | os.PathLike) -> tuple[list[WorldSource], WorldSettings]:
    """The test split's worlds of a dataset and its settings; NavigationError without one."""
    from mtgnav.data.format import read_manifest, verify_shard

    root = Path(root)
    man = read_manifest(root)
    names = man["splits"].get("test", [])
    if not names:
        raise NavigationError(f"{root}: the dataset has no test split to navigate in")
    settings = WorldSettings.from_dataset(man["settings"], where=f"{root}/manifest.json")
    entries = {e["name"]: e for e in man["worlds"]}
    sources = [
        WorldSource(n, int(entries[n]["seed"]), str(verify_shard(root, entries[n]))) for n in names
    ]
    return sources, settings


def check_workers(workers: int) -> None:
    """ConfigError unless ``workers`` (processes) is within MAX_WORKERS."""
    if workers > MAX_WORKERS:
        raise ConfigError(f"--workers {workers:,} exceeds the bound {MAX_WORKERS}")


def procedural_worlds(n: int, seed: int) -> list[WorldSource]:
    """``n`` fresh campuses seeded ``world_seed(seed, i, "navigation")``."""
    if n < 1:
        raise ConfigError(f"--worlds {n}: navigate in at least 1 world")
    if n > MAX_WORLDS:
        raise ConfigError(f"--worlds {n:,} exceeds the bound {MAX_WORLDS:,}")
    return [WorldSource(f"bench-{i:02d}", world_seed(seed, i, "navigation")) for i in range(n)]


def make_planner(name: str, world: NavWorld) -> Planner:
    """A fresh planner of ``name`` (registered generator or checkpoint folder) for ``world``'s
    sensor and task; a generator that needs the map or the goal (``registry.Entry.needs``) is
    built afresh for ``world``, the others once per process.

    Its safety check ignores returns within the robot's radius only (a real robot's own body
    needs the planner's default 1 m; the simulated lidar never sees the robot, and a pedestrian
    a metre away must count).
    """
    settings = world.settings
    task, sensor = settings.task, settings.sensor
    if privileged(name):
        gen = make_generator(name, task=task, sensor=sensor, world=world.map)
    else:
        key = (name, repr(sensor), repr(task))
        if key not in _GENERATORS:  # loaded once per process, reset per run
            _GENERATORS.clear()
            _GENERATORS[key] = Planner(name, sensor=sensor, task=task).generator
        gen = _GENERATORS[key]
        if hasattr(gen, "threads"):
            gen.threads = 1  # pinned, whatever the number of workers
    config = PlannerConfig(safety=SafetyConfig(ignore_within=task.robot_radius))
    return Planner(gen, sensor=sensor, task=task, config=config)


_GENERATORS: dict[tuple[str, str, str], Any] = {}  # per process: the last learned generator


def privileged(name: str) -> bool:
    """Whether the generator registered as ``name`` is told the map or the goal (a simulation
    planner); NavigationError for one that reads the evaluation frame, which no run has."""
    entry = registry.entry(name)
    if entry is None:
        return False
    if "frame" in entry.needs:
        others = [n for n in registry.names() if "goal" in registry.entry(n).needs]
        raise NavigationError(
            f"planner {name!r} reads the evaluation frame's ground truth, which a navigation run "
            f"does not have; the navigation planners that are told the goal: {others}"
        )
    return bool(entry.needs & {"map", "goal"})


def pin_threads() -> None:
    """One torch and one numba thread: a run's result does not depend on the thread count."""
    import numba
    import torch

    numba.set_num_threads(1)
    torch.set_num_threads(1)


def run_row(planner: str, pair: Pair, index: int, run: NavRun, max_speed: float) -> dict[str, Any]:
    """One CSV row of a run (metres, seconds)."""
    row: dict[str, Any] = {
        "planner": planner,
        "pair": index,
        "world": pair.world,
        "seed": pair.seed,
        "outcome": run.outcome,
        "success": run.success,
        "time_s": round(run.time, 3),
        "distance_m": round(run.distance, 3),
        "shortest_m": pair.shortest,
        "straight_m": round(pair.straight, 3),
        "final_distance_m": round(run.final_distance, 3),
        "nt_m": round(sum(run.nt_distance.values()), 3),
        "revisited_share": round(run.revisited_share, 4),
        "contacts_standing": run.contacts_standing,
    }
    for c in NT_CLASSES:
        row[f"nt_{c}_m"] = round(run.nt_distance[c], 3)
    lat = [p.latency_ms for p in run.plans]
    row |= {
        "spl": round(spl(run.success, pair.shortest, run.distance), 4),
        "barn": round(barn_score(run.success, pair.shortest / max_speed, run.time), 4),
        "n_plans": len(run.plans),
        "recoveries": sum(  # recoveries begun: plans after which the navigator recovers
            p.command == "recovering" and (i == 0 or run.plans[i - 1].command != "recovering")
            for i, p in enumerate(run.plans)
        ),
        "latency_ms_median": round(float(np.median(lat)), 3) if lat else math.nan,
    }
    for stage in PLAN_STAGES:  # where the planning time goes (Plan.timings_ms)
        ms = [p.stages_ms[stage] for p in run.plans if stage in p.stages_ms]
        row[f"latency_{stage}_ms_median"] = round(float(np.median(ms)), 3) if ms else math.nan
    return row


_WORLDS: dict[tuple[str, int], tuple[NavWorld, list[WalkwayGraph]]] = {}  # per worker process:
# the last world built and its walkway graph (made on first use)


def _world(source: WorldSource, settings: WorldSettings) -> NavWorld:
    key = (source.name, source.seed)
    if key not in _WORLDS:
        _WORLDS.clear()
        _WORLDS[key] = (NavWorld.build(source.load(settings), settings, source.seed), [])
    return _WORLDS[key][0]


def _graph(source: WorldSource, settings: WorldSettings) -> WalkwayGraph:
    world = _world(source, settings)
    graphs = _WORLDS[(source.name, source.seed)][1]
    if not graphs:
        graphs.append(walkway_graph(world))
    return graphs[0]


def pair_route(graph: WalkwayGraph, pair: Pair, cfg: DegradeConfig) -> tuple[Route, bool]:
    """The degraded route of ``pair`` (seeded by its seed) and whether it is the straight-line
    fallback."""
    plan = degraded_route(graph, np.asarray(pair.start[:2]), np.asarray(pair.goal), pair.seed, cfg)
    return Route(plan.points, where=f"pair {pair.world} route"), plan.fallback


def drive_row(
    name: str, source: WorldSource, cfg: BenchmarkConfig, pair: Pair, *, record: bool = False
) -> tuple[NavRun, bool | None]:
    """One run of row ``name`` (a planner with options) on ``pair``: the run and, for a row
    with the route, whether the route was the straight-line fallback."""
    planner, options = parse_row(name)
    world = _world(source, cfg.settings)
    route, fallback = None, None
    if "route" in options:
        route, fallback = pair_route(_graph(source, cfg.settings), pair, cfg.degrade)
    localisation = GnssLocalisation(cfg.gnss) if "gnss" in options else None
    run = navigate(world, _navigator(name, source, world, cfg.nav), pair.start, pair.goal,
                   cfg.nav, pair.seed, shortest=pair.shortest, record=record, route=route,
                   localisation=localisation)  # fmt: skip
    return run, fallback


_NAVIGATORS: dict[tuple[str, str, int, str], Navigator] = {}  # per process, in one world


def _navigator(name: str, source: WorldSource, world: NavWorld, nav: NavConfig) -> Navigator:
    """The process's navigator of row ``name`` (a planner with options: one navigator per row,
    so that a row without a route never keeps another's) in ``world`` (``navigate`` resets
    it)."""
    key = (name, source.name, source.seed, repr(nav.navigator))
    if key not in _NAVIGATORS:
        if any(k[1:3] != key[1:3] for k in _NAVIGATORS):
            _NAVIGATORS.clear()
        _NAVIGATORS[key] = Navigator(make_planner(parse_row(name)[0], world), nav.navigator)
    return _NAVIGATORS[key]


def _run_pair(job) -> list[tuple[dict[str, Any], list[float]]]:
    """All rows on one pair: (row, latencies) per row."""
    source, cfg, pair, index, rows = job
    out = []
    for name in rows:
        run, fallback = drive_row(name, source, cfg, pair)
        row = run_row(name, pair, index, run, cfg.nav.motion.max_speed)
        if fallback is not None:
            row["route_fallback"] = fallback
        out.append((row, [p.latency_ms for p in run.plans]))
    return out


def draw_pairs(sources: list[WorldSource], cfg: BenchmarkConfig) -> list[tuple[WorldSource, Pair]]:
    """The benchmark's pairs: ``cfg.pairs`` spread over the worlds (the first worlds get one
    more when they do not divide evenly), drawn from seeds derived from ``cfg.seed``."""
    out = []
    for i, source in enumerate(sources):
        n = cfg.pairs // len(sources) + (i < cfg.pairs % len(sources))
        if n == 0:
            continue
        world = _world(source, cfg.settings)
        seed = int(np.random.SeedSequence([cfg.seed, i]).generate_state(1)[0])
        out += [(source, p) for p in sample_pairs(world, n, cfg.distance, seed)]
    return out


def run_benchmark(
    planners: list[str],
    sources: list[WorldSource],
    cfg: BenchmarkConfig,
    out: str | os.PathLike,
    workers: int = 1,
    progress: bool = True,
) -> dict[str, Any]:
    """Drive every row (``planners``: planner names with options, ``parse_row``) over the pairs;
    write results.json, runs.csv and table.md into ``out``; return the results. Planner names
    are checked (loaded once) before any driving."""
    check_workers(workers)
    out = writable_dir(out)
    if len(set(planners)) != len(planners):
        raise NavigationError(f"--planner lists a planner twice: {planners}")
    probe = _world(sources[0], cfg.settings)
    for name in dict.fromkeys(parse_row(n)[0] for n in planners):
        make_planner(name, probe)  # fails fast on a bad name or a checkpoint for another lidar
    pairs = draw_pairs(sources, cfg)
    jobs = [(s, cfg, p, i, planners) for i, (s, p) in enumerate(pairs)]
    results: list[list[tuple[dict[str, Any], list[float]]]] = [[] for _ in jobs]
    bar = tqdm(total=len(jobs) * len(planners), desc="runs", unit="run", disable=not progress)
    if workers <= 1:
        pin_threads()
        for i, job in enumerate(jobs):
            results[i] = _run_pair(job)
            bar.update(len(planners))
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(min(workers, len(jobs)), initializer=pin_threads) as pool:
            for i, res in enumerate(pool.imap(_run_pair, jobs)):
                results[i] = res
                bar.update(len(planners))
    bar.close()
    rows = [row for res in results for row, _ in res]
    if any("route_fallback" in r for r in rows):  # one CSV header: rows without a route get ""
        for r in rows:
            r.setdefault("route_fallback", "")
    summary = {}
    for name in planners:
        mine = [(row, lat) for res in results for row, lat in res if row["planner"] == name]
        summary[name] = summarize([r for r, _ in mine], [x for _, lat in mine for x in lat])
    result = {
        "mtgnav_version": mtgnav.__version__,
        "config": to_dict(cfg),
        "worlds": [to_dict_source(s) for s in sources],
        "planners": planners,
        "pairs": [
            {
                "index": i,
                "world": p.world,
                "start": list(p.start),
                "goal": list(p.goal),
                "shortest_m": p.shortest,
                "straight_m": round(p.straight, 3),
                "seed": p.seed,
            }
            for i, (_, p) in enumerate(pairs)
        ],  # fmt: skip
        "summary": summary,
        "runs": rows,
    }
    atomic_write_json(out / "results.json", _finite(result))
    atomic_write_text(out / "runs.csv", _csv(rows))
    atomic_write_text(out / "table.md", markdown_table(summary) + "\n")
    return result


def to_dict_source(s: WorldSource) -> dict[str, Any]:
    return {"name": s.name, "seed": s.seed, "shard": s.shard}


def _finite(obj: Any) -> Any:
    """``obj`` with NaN floats as None (strict JSON)."""
    if isinstance(obj, float):
        return None if math.isnan(obj) else obj
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _fmt(x: float, digits: int = 2) -> str:
    return "N/A" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def success_cell(s: dict[str, Any]) -> str:
    """``0.72 [0.58, 0.83] (36/50)``: the success rate, its Wilson 95% interval, the counts."""
    lo, hi = s["success_ci95"]
    return f"{s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] ({s['successes']}/{s['runs']})"


def markdown_table(summary: dict[str, dict[str, Any]]) -> str:
    """The per-row summary as a Markdown table (events per km: stuck / recoveries / timeouts /
    off the walkways; the revisited share; pedestrians walking into the robot at rest per km)."""
    head = (
        "| Method | Success [95% CI] | Collisions /km | Events /km: stuck / recov. / timeout / "
        "off-route | Revisited | Standing contacts /km | NT /km | road / grass / curb /km | SPL "
        "| Path / shortest | Time to goal [s] | Replans /run | Plan latency [ms] | BARN |"
    )
    lines = [head, "|" + "---|" * 14]
    for name, s in summary.items():
        by, ev = s["nt_per_km_by_class"], s["events_per_km"]
        events = " / ".join(
            _fmt(ev.get(f"{k}_per_km", math.nan), 1)
            for k in ("stuck", "recoveries", "timeout", "off_route")
        )
        revisited = s.get("revisited_share", math.nan)
        lines.append(
            f"| {row_label(name)} | {success_cell(s)} "
            f"| {_fmt(s['collisions_per_km'], 1)} | {events} "
            f"| {'N/A' if math.isnan(revisited) else f'{100 * revisited:.0f}%'} "
            f"| {_fmt(s.get('contacts_standing_per_km', math.nan), 1)} "
            f"| {_fmt(s['nt_per_km'], 0)} "
            f"| {_fmt(by['road'], 0)} / {_fmt(by['grass'], 0)} / {_fmt(by['curb'], 0)} "
            f"| {_fmt(s['spl'])} | {_fmt(s['path_ratio'])} | {_fmt(s['time_to_goal_s'], 0)} "
            f"| {_fmt(s['replans_per_run'], 0)} "
            f"| {_fmt(s['latency_ms_median'], 1)} ({_fmt(s['latency_ms_p90'], 1)}) "
            f"| {_fmt(s['barn'], 3)} |"
        )
    return "\n".join(lines)


def outcome_table(summary: dict[str, dict[str, Any]]) -> str:
    """How each planner's runs ended, as a Markdown table."""
    from mtgnav.navigation.loop import OUTCOMES

    lines = ["| Method | " + " | ".join(OUTCOMES) + " |", "|" + "---|" * (len(OUTCOMES) + 1)]
    for name, s in summary.items():
        counts = " | ".join(str(s["outcomes"].get(o, 0)) for o in OUTCOMES)
        lines.append(f"| {row_label(name)} | {counts} |")
    return "\n".join(lines)
