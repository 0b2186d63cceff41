"""Simulated VLP-16 throughput: scans/s at 16 x 1800 rays in a 200 m x 200 m procedural campus.

Run: ``.venv/bin/python benchmarks/bench_lidar.py``. Prints scans/s with 1 and 2 numba threads.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from mtgnav.sensors.lidar import Lidar, LidarConfig
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.classes import Cls
from mtgnav.world.scene import build_scene


def scans_per_second(lidar: Lidar, scene, poses: np.ndarray, people: np.ndarray):
    """(wall, cpu) scans per second over the poses, best of 3 rounds.

    Wall rate is what a caller gets; the rate per CPU second is the per-core throughput, which
    other load on a shared machine barely changes.
    """
    rng = np.random.default_rng(0)
    lidar.scan(scene, poses[0], people, rng)
    wall = cpu = np.inf
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        for pose in poses:
            lidar.scan(scene, pose, people, rng)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return len(poses) / wall, len(poses) / cpu


def main() -> None:
    m = generate_campus(CampusConfig(), seed=0)
    scene = build_scene(m, seed=0)
    rng = np.random.default_rng(1)
    cells = np.argwhere(m.classes == Cls.SIDEWALK)
    picks = cells[rng.choice(len(cells), 60)]
    xy = m.frame.cell_centre(picks)
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, len(xy))])
    people = np.column_stack(
        [xy[:20] + rng.normal(0, 5, (20, 2)), np.full(20, 0.25), np.full(20, 1.7)]
    )
    lidar = Lidar(SensorSpec(), LidarConfig())
    r, w = lidar.geometry.shape
    print(f"world {m.name} {m.shape[1] * m.resolution:.0f} m x {m.shape[0] * m.resolution:.0f} m")
    for threads in (1, 2):
        numba.set_num_threads(threads)
        wall, cpu = scans_per_second(lidar, scene, poses, people)
        print(
            f"{r} x {w} rays, {threads} thread(s): {wall:.1f} scans/s, "
            f"{cpu:.1f} scans per CPU second"
        )


if __name__ == "__main__":
    main()
