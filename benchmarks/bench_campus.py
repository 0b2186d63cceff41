"""Time procedural campus generation and pedestrian queries on the default 200 m x 200 m world.

Run: .venv/bin/python benchmarks/bench_campus.py [--seeds N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.people import Crowd, PeopleConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="number of worlds to generate")
    args = ap.parse_args()
    cfg = CampusConfig()
    generate_campus(CampusConfig(size_m=(40.0, 40.0)), 0)  # warm up imports and caches
    times = []
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        m = generate_campus(cfg, seed)
        times.append(time.perf_counter() - t0)
    t = np.array(times)
    h, w = m.shape
    print(f"generate_campus {w}x{h} cells: median {np.median(t):.3f} s, max {t.max():.3f} s")

    t0 = time.perf_counter()
    crowd = Crowd.spawn(m, PeopleConfig(), 0)
    spawn = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k in range(1000):
        crowd.cylinders(0.1 * k)
    query = (time.perf_counter() - t0) / 1000
    print(f"Crowd.spawn ({len(crowd)} people): {spawn:.3f} s, cylinders(t): {query * 1e6:.0f} us")


if __name__ == "__main__":
    main()
