"""Simulated scans whose bytes are kept as a golden (``data/lidar_golden.json``): datasets are
built from these scans, so a faster simulator must give them bit for bit.

Run ``python tests/sensors/lidar_golden.py`` to rewrite the golden: only after a deliberate
change of the simulator's output (which changes every dataset built with it).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from mtgnav.sensors.lidar import Lidar, LidarConfig
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.classes import Cls
from mtgnav.world.scene import build_scene

GOLDEN = Path(__file__).parent / "data" / "lidar_golden.json"
LIDARS = {
    "vlp16": (SensorSpec(), LidarConfig()),
    "coarse_noiseless": (
        SensorSpec(azimuth_resolution_deg=1.0, max_range=60.0),
        LidarConfig(range_noise_std=0.0, dropout=0.0, intensity_noise_std=0.0),
    ),
}


def golden_scans() -> dict[str, str]:
    """sha256 of ranges and intensity bytes of 6 scans per lidar of ``LIDARS``, keyed
    ``lidar/scan``: sidewalk poses of a small procedural campus with people around."""
    m = generate_campus(CampusConfig(size_m=(80.0, 80.0)), seed=1)
    scene = build_scene(m, seed=1)
    rng = np.random.default_rng(0)
    cells = np.argwhere(m.classes == Cls.SIDEWALK)
    xy = m.frame.cell_centre(cells[rng.choice(len(cells), 6)])
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, len(xy))])
    people = np.column_stack([xy + rng.normal(0, 3, xy.shape), np.full(6, 0.25), np.full(6, 1.7)])
    out = {}
    for name, (sensor, cfg) in LIDARS.items():
        lidar = Lidar(sensor, cfg)
        for i, pose in enumerate(poses):
            scan = lidar.scan(scene, pose, people, np.random.default_rng(i))
            digest = hashlib.sha256(scan.ranges.tobytes() + scan.intensity.tobytes())
            out[f"{name}/{i}"] = digest.hexdigest()
    return out


if __name__ == "__main__":
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(golden_scans(), indent=1) + "\n")
    print(f"{GOLDEN} written", file=sys.stderr)
