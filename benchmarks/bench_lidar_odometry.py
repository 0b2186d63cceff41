"""Accuracy and speed of lidar odometry (scan-to-scan ICP) on simulated drives, against the true
motion of the robot.

Run: .venv/bin/python benchmarks/bench_lidar_odometry.py [--seeds N] [--frames N] [--res DEG]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mtgnav.bags import BagReader
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.record import RecordConfig, record_bag
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="campuses (one drive each)")
    ap.add_argument("--frames", type=int, default=100, help="clouds per drive (10 Hz)")
    ap.add_argument("--res", type=float, default=1.0, help="lidar azimuth resolution [deg]")
    args = ap.parse_args()
    sensor = SensorSpec(azimuth_resolution_deg=args.res, scan_period=0.1)
    cfg = RecordConfig(format="ros2-mcap", odom_topic=None)
    errors, pairs, registered, seconds = [], 0, 0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            world = generate_campus(CampusConfig(size_m=(120.0, 120.0)), seed)
            path = Path(tmp) / f"drive{seed}"
            robot = RobotConfig(sim_rate=50.0)
            rec = record_bag(world, path, args.frames, seed, sensor=sensor, robot=robot, cfg=cfg)
            t0 = time.perf_counter()
            with BagReader(path) as bag:
                odom = bag.lidar_odometry("/velodyne_points", sensor.mount_height)
            seconds += time.perf_counter() - t0
            pairs += args.frames - 1
            registered += len(odom.stamp_ns)
            errors.append(np.abs(odom.values - rec.lidar_velocities(odom.stamp_ns)))
    err = np.concatenate(errors)
    print(
        f"{args.seeds} drives x {args.frames} clouds, {args.res:g} deg lidar: {registered} of "
        f"{pairs} pairs registered; mean |error| v {err[:, 0].mean():.3f} m/s, "
        f"w {err[:, 1].mean():.4f} rad/s (95th percentile v {np.percentile(err[:, 0], 95):.3f}, "
        f"w {np.percentile(err[:, 1], 95):.4f}); {1e3 * seconds / pairs:.1f} ms per cloud "
        "(decoding included)"
    )


if __name__ == "__main__":
    main()
