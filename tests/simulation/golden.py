"""The data drives pinned by ``data/drive_golden.json``: which drives, and their fingerprint.

Recorded from the data drive as it was before the vehicle was shared with the closed loop
(commit 79e1b3e); rewrite it (``cd tests/simulation && python golden.py``) only for a change to the
drives that is meant, as it changes the dataset id of every build.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
from sim_worlds import grid_campus

from mtgnav.config import to_dict
from mtgnav.data.format import settings_hash
from mtgnav.simulation.drive import RobotConfig, drive
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.campus import CampusConfig, generate_campus

GOLDEN = Path(__file__).parent / "data" / "drive_golden.json"
SAMPLES = 40  # poses and odometry readings stored verbatim per drive


def cases() -> dict[str, tuple]:
    """name -> (world, RobotConfig, lidar frames, seed): a grid campus with stops and U-turns,
    one with frequent stops, and a procedural campus like the dataset's."""
    grid = grid_campus()
    campus = generate_campus(CampusConfig(size_m=(80.0, 80.0)), 1)
    return {
        "grid": (grid, RobotConfig(goal_distance=(20.0, 50.0)), 240, 3),
        "stops": (grid, RobotConfig(goal_distance=(10.0, 30.0), stop_rate=0.3), 200, 5),
        "procedural": (campus, RobotConfig(), 150, 2),
    }


def digest(a: np.ndarray, decimals: int = 6) -> str:
    """sha256 of ``a`` rounded to ``decimals`` (float noise below that does not count)."""
    return hashlib.sha256(np.round(a, decimals).astype(np.float64).tobytes()).hexdigest()


def fingerprint(world, cfg, frames: int, seed: int) -> dict:
    """Shapes, hashes and evenly spaced samples of one drive's poses and odometry."""
    d = drive(world, cfg, SensorSpec(), TaskSpec(), frames, seed)
    pi = np.linspace(0, len(d.poses) - 1, SAMPLES).round().astype(int)
    oi = np.linspace(0, len(d.odom) - 1, SAMPLES).round().astype(int)
    return {
        "n_poses": len(d.poses),
        "n_odom": len(d.odom),
        "poses_sha256": digest(d.poses),
        "odom_sha256": digest(d.odom),
        "pose_index": pi.tolist(),
        "poses": d.poses[pi].tolist(),
        "odom_index": oi.tolist(),
        "odom": d.odom[oi].tolist(),
    }


def robot_settings_id() -> str:
    """Hash of the default RobotConfig as the dataset's settings store it (its keys and values
    enter every dataset id)."""
    return settings_hash(to_dict(RobotConfig()))


if __name__ == "__main__":
    record = {name: fingerprint(*case) for name, case in cases().items()}
    record["robot_settings_id"] = robot_settings_id()
    GOLDEN.write_text(json.dumps(record, indent=1) + "\n")
