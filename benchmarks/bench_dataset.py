"""Dataset build throughput: scans/s, ground-truth frames/s and samples/s end to end.

    .venv/bin/python benchmarks/bench_dataset.py [--worlds 4] [--frames 100] [--workers 2]

The stage rates are measured single-process on one world; the end-to-end rate builds a whole
dataset with the given number of worker processes (what ``mtgnav data synth`` does).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time

import numba
import numpy as np

from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig
from mtgnav.groundtruth import GroundTruthPlanner
from mtgnav.sensors.lidar import Lidar
from mtgnav.simulation.drive import drive
from mtgnav.world.campus import generate_campus
from mtgnav.world.people import Crowd
from mtgnav.world.scene import build_scene


def stage_rates(cfg: DatasetConfig, frames: int) -> dict[str, float]:
    numba.set_num_threads(1)
    world = generate_campus(cfg.campus, 7)
    scene = build_scene(world, cfg.scene, 7)
    crowd = Crowd.spawn(world, cfg.people, 7)
    dr = drive(world, cfg.robot, cfg.sensor, cfg.task, frames, 7)
    lidar = Lidar(cfg.sensor, cfg.lidar)
    planner = GroundTruthPlanner(world, cfg.task, cfg.groundtruth)
    lidar.scan(scene, dr.lidar_poses[0], crowd.cylinders(0.0), np.random.default_rng(0))
    planner.plan(dr.lidar_poses[0])
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for p, t in zip(dr.lidar_poses, dr.lidar_t, strict=False):
        lidar.scan(scene, p, crowd.cylinders(float(t)), rng)
    t1 = time.perf_counter()
    for p in dr.lidar_poses:
        planner.plan(p)
    t2 = time.perf_counter()
    return {"scans_per_s": frames / (t1 - t0), "gt_frames_per_s": frames / (t2 - t1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=4)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cfg = DatasetConfig(frames_per_world=args.frames)
    rates = stage_rates(cfg, args.frames)
    print(f"lidar (1 thread, 16 x 1800 rays, 200 m world): {rates['scans_per_s']:.1f} scans/s")
    print(f"ground truth (1 thread):                       {rates['gt_frames_per_s']:.1f} frames/s")
    out = tempfile.mkdtemp(prefix="mtgnav-bench-")
    try:
        t0 = time.perf_counter()
        man = build_dataset(cfg, synth_specs(args.worlds, 0), out, args.workers, progress=False)
        dt = time.perf_counter() - t0
    finally:
        shutil.rmtree(out)
    n = man["counts"]["samples"]
    print(
        f"end to end ({args.workers} workers, {args.worlds} worlds): {n / dt:.1f} samples/s, "
        f"{man['counts']['bytes'] / n / 1000:.1f} kB/sample on disk "
        f"-> 10,000 samples in {10000 / (n / dt) / 60:.1f} min"
    )


if __name__ == "__main__":
    main()
