"""Cost of the closed-loop benchmark per run and row, and the default benchmark's estimated time.

Drives the benchmark's pairs (``--worlds``, ``--pairs``, seed 1) with the given rows in this one
process (threads pinned as in the benchmark), timing every run in CPU seconds (process time,
so the figure holds on a loaded machine) and wall seconds, and writes the benchmark's table and
outcomes for these runs. The estimate of a benchmark is its runs' CPU seconds spread over the
workers (each worker one core), plus the world builds.

Run: PYTHONPATH=src .venv/bin/python benchmarks/bench_nav_cost.py --worlds 3 --pairs 12
     [--planner mtg --planner map-oracle ...] [--out runs/nav-cost]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

from mtgnav._io import atomic_write_text
from mtgnav.navigation.benchmark import (
    DEFAULT_PLANNERS,
    BenchmarkConfig,
    _world,
    benchmark_rows,
    draw_pairs,
    drive_row,
    markdown_table,
    outcome_table,
    pin_threads,
    procedural_worlds,
    run_row,
)
from mtgnav.navigation.metrics import summarize


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=3)
    ap.add_argument("--pairs", type=int, default=12)
    ap.add_argument("--planner", action="append", help="default: the benchmark's planners")
    ap.add_argument("--no-route", action="store_true", help="no route rows")
    ap.add_argument("--no-gnss", action="store_true", help="no GNSS row")
    ap.add_argument("--out", type=Path, default=Path("runs/nav-cost"))
    args = ap.parse_args()
    pin_threads()
    rows = benchmark_rows(args.planner or DEFAULT_PLANNERS, not args.no_route, not args.no_gnss)
    cfg = BenchmarkConfig(pairs=args.pairs)
    sources = procedural_worlds(args.worlds, cfg.seed)
    t0 = time.process_time()
    pairs = draw_pairs(sources, cfg)
    setup_cpu = time.process_time() - t0
    cpu, wall, runs = defaultdict(list), defaultdict(list), defaultdict(list)
    for index, (source, pair) in enumerate(pairs):
        _world(source, cfg.settings)
        for name in rows:
            c0, w0 = time.process_time(), time.perf_counter()
            run, fallback = drive_row(name, source, cfg, pair)
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - w0)
            row = run_row(name, pair, index, run, cfg.nav.motion.max_speed)
            if fallback is not None:
                row["route_fallback"] = fallback
            runs[name].append((row, [p.latency_ms for p in run.plans]))
            print(f"pair {index} {name}: {run.outcome}, {cpu[name][-1]:.1f} s CPU", flush=True)
    summary = {n: summarize([r for r, _ in runs[n]], [x for _, lat in runs[n] for x in lat])
               for n in rows}  # fmt: skip
    lines = ["| Row | runs | CPU s/run (mean) | CPU s/run (max) | wall s/run (mean) |",
             "|---|---|---|---|---|"]  # fmt: skip
    for n in rows:
        c, w = cpu[n], wall[n]
        lines.append(f"| {n} | {len(c)} | {sum(c) / len(c):.1f} | {max(c):.1f} "
                     f"| {sum(w) / len(w):.1f} |")  # fmt: skip
    per_pair = sum(sum(c) for c in cpu.values()) / len(pairs)
    build = setup_cpu / max(args.worlds, 1)
    lines += ["", f"pairs: {len(pairs)}; rows: {len(rows)}; CPU per pair (all rows): "
              f"{per_pair:.0f} s; world build, pair draw: {build:.0f} s CPU per world"]  # fmt: skip
    for n_pairs, n_worlds in ((50, 10), (30, 10), (20, 5)):
        est = (n_pairs * per_pair + n_worlds * build) / 2 / 60
        lines.append(f"estimate, {n_pairs} pairs over {n_worlds} worlds, 2 workers: {est:.0f} min")
    text = "\n".join(lines)
    text += "\n\n" + markdown_table(summary) + "\n\n" + outcome_table(summary) + "\n"
    atomic_write_text(args.out / "cost.md", text)
    print(text)


if __name__ == "__main__":
    main()
