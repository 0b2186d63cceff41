"""The dataset build on Ray: 1 vs 2 workers (CPUs of a local Ray instance), the same dataset id.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_ray_build.py [--workers 1 2] [--worlds 8]
        [--frames 10] [--no-local]

For each worker count: a local Ray instance of that many CPUs (its start-up timed apart), one
warm-up build of a 1-frame world per worker (Ray starts its worker processes and numba loads
its compiled kernels there), then ``build_dataset(..., executor="ray")`` of ``--worlds`` small
procedural campuses (80 m, the default 16 x 1800 lidar) into a fresh folder, timed. Prints
worlds/s, samples/s, the speed-up over the first worker count and the dataset ids; then the
local build (the default process pool, 2 workers) of the same worlds, timed the same way. Every
id must be equal, Ray's and the local one; exits 1 when they are not. The target (issue 18) is
2 workers >= 1.8 x as fast as 1 on an idle 2-core machine: the load average is printed before
and after.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import ray

from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig
from mtgnav.world.campus import CampusConfig


def timed_build(workers: int, cfg: DatasetConfig, worlds: int, root: Path) -> dict:
    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, logging_level=logging.WARNING)
    try:
        started = time.perf_counter()
        warm = DatasetConfig(campus=cfg.campus, frames_per_world=1, seed=cfg.seed + 1)
        quiet = logging.getLogger("mtgnav.data.builder")
        level, _ = quiet.level, quiet.setLevel(logging.ERROR)  # no "no val split" warning
        try:
            out = root / f"warm{workers}"
            build_dataset(warm, synth_specs(workers, 99), out, progress=False, executor="ray")
        finally:
            quiet.setLevel(level)
        t1 = time.perf_counter()
        specs = synth_specs(worlds, cfg.seed)
        man = build_dataset(cfg, specs, root / f"ds{workers}", progress=False, executor="ray")
        t2 = time.perf_counter()
    finally:
        ray.shutdown()
    return {
        "start_s": started - t0,
        "warm_s": t1 - started,
        "build_s": t2 - t1,
        "samples": man["counts"]["samples"],
        "id": man["id"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--frames", type=int, default=10, help="samples per world")
    ap.add_argument("--no-local", action="store_true", help="skip the local build")
    args = ap.parse_args()
    cfg = DatasetConfig(
        campus=CampusConfig(size_m=(80.0, 80.0)), frames_per_world=args.frames, seed=11
    )
    print(
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {args.worlds} worlds "
        f"x {args.frames} samples"
    )
    ids, base = set(), None
    with tempfile.TemporaryDirectory(prefix="mtgnav-bench-ray-") as tmp:
        for workers in args.workers:
            r = timed_build(workers, cfg, args.worlds, Path(tmp))
            base = base or r["build_s"]
            ids.add(r["id"])
            print(
                f"{workers} Ray worker(s): {r['build_s']:6.1f} s, "
                f"{args.worlds / r['build_s']:.2f} worlds/s, {r['samples'] / r['build_s']:.1f} "
                f"samples/s, x{base / r['build_s']:.2f} (Ray start {r['start_s']:.1f} s, warm-up "
                f"{r['warm_s']:.1f} s), dataset id {r['id']}"
            )
        if args.no_local:
            print(f"load average {os.getloadavg()[0]:.2f} after; Ray ids equal: {len(ids) == 1}")
            return 0 if len(ids) == 1 else 1
        t0 = time.perf_counter()
        man = build_dataset(cfg, synth_specs(args.worlds, cfg.seed), Path(tmp) / "local",
                            workers=2, progress=False)  # fmt: skip
        took = time.perf_counter() - t0
        ids.add(man["id"])
        print(
            f"local process pool (2 workers): {took:6.1f} s, {args.worlds / took:.2f} worlds/s, "
            f"dataset id {man['id']}"
        )
    print(f"load average {os.getloadavg()[0]:.2f} after; Ray and local ids equal: {len(ids) == 1}")
    return 0 if len(ids) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
