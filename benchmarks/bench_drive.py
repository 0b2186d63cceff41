"""Data-drive speed: simulated ticks per second of ``simulation.drive.drive`` (routing included).

    .venv/bin/python benchmarks/bench_drive.py [--frames 600] [--repeats 5]

One 200 m procedural campus (the default dataset's), the default robot; the first drive
compiles (numba, cached on disk) and is not timed; the best of ``--repeats`` drives is
reported, and apart from it the time inside the numba follower (``follow_route``; ``_follow``
in checkouts before the shared vehicle), the part the vehicle changed; the rest is the
costmap and the routes' Dijkstra searches. Run it with another checkout on PYTHONPATH to
compare two versions under the same load.
"""

from __future__ import annotations

import argparse
import time

import numba

from mtgnav.data.config import DatasetConfig
from mtgnav.simulation import drive as drive_module
from mtgnav.simulation.drive import drive
from mtgnav.world.campus import generate_campus


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    numba.set_num_threads(1)
    cfg = DatasetConfig()
    world = generate_campus(cfg.campus, 7)
    drive(world, cfg.robot, cfg.sensor, cfg.task, 10, 0)  # compile
    name = "follow_route" if hasattr(drive_module, "follow_route") else "_follow"
    follow = getattr(drive_module, name)
    spent = [0.0]

    def timed(*a):
        t0 = time.perf_counter()
        try:
            return follow(*a)
        finally:
            spent[0] += time.perf_counter() - t0

    setattr(drive_module, name, timed)
    best, best_follow, ticks = float("inf"), 0.0, 0
    for seed in range(args.repeats):
        spent[0] = 0.0
        t0 = time.perf_counter()
        d = drive(world, cfg.robot, cfg.sensor, cfg.task, args.frames, seed + 1)
        dt = time.perf_counter() - t0
        if dt < best:
            best, best_follow, ticks = dt, spent[0], len(d.t)
    print(
        f"drive of {args.frames} lidar frames ({ticks} ticks): {best * 1000:.0f} ms, of which "
        f"{name} {best_follow * 1000:.1f} ms ({ticks / max(best_follow, 1e-9) / 1e6:.2f} M "
        "ticks/s)"
    )


if __name__ == "__main__":
    main()
