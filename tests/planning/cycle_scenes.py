"""Scenes whose plans are kept as a golden (``data/planner_golden.npz``): the planner's outputs
made by the code before the planner cycle was compiled, which the compiled cycle must reproduce.

Each scene feeds clouds (or an observation) and odometry to planners and returns their plans
by name. Run ``python tests/planning/cycle_scenes.py`` to rewrite the golden: only after a
deliberate change of what the planner outputs.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from mtgnav.planning import Planner, PlannerConfig
from mtgnav.sensors.lidar import Lidar
from mtgnav.sensors.pointcloud import as_points
from mtgnav.sensors.scan import Scan
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec
from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.classes import Cls
from mtgnav.world.scene import SceneConfig, build_scene

GOLDEN = Path(__file__).parent / "data" / "planner_golden.npz"
XT16 = Path(__file__).parents[1] / "data/real_scans/hesai_xt16_1732848128093928016.pcd"
SENSOR = SensorSpec()
GENERATORS = ("mtg", "geometric", "straight")
CAMPUS_V, CAMPUS_W = 1.0, 0.25  # [m/s], [rad/s]
FIELDS = ("raw_trajectories", "trajectories", "clear_length", "path_length", "blocked")


def _odometry(planner: Planner, v: float, w: float, t0: float, t1: float) -> None:
    for t in np.arange(t0, t1 + 1e-9, SENSOR.velocity_period):
        planner.add_odometry(v, w, float(t))


def _turned(xyz: np.ndarray, yaw: float) -> np.ndarray:
    """Points (N, 3) of a static world given in frame 0, seen after a turn by ``yaw`` [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = xyz[:, 0], xyz[:, 1]
    return np.stack([c * x + s * y, -s * x + c * y, xyz[:, 2]], axis=-1).astype(np.float32)


def _stream(clouds: list, v: float, w: float, goal, config: PlannerConfig | None = None) -> dict:
    """Plans of every generator after each of ``clouds`` (oldest first, one scan period apart)
    from the third on, the robot driving (v, w)."""
    plans = {}
    for name in GENERATORS:
        planner = Planner(name, config=config)
        period = SENSOR.scan_period
        _odometry(planner, v, w, -1.5, 0.0)
        for i, cloud in enumerate(clouds):
            t = i * period
            if i:
                _odometry(planner, v, w, (i - 1) * period + 0.05, t)
            planner.add_scan(cloud, t)
            if i >= SENSOR.n_scans - 1:
                plans[f"{name}/{i}"] = planner.plan(goal=goal)
    return plans


def xt16_scene() -> dict:
    """The real Hesai room scan, seen from 4 headings of a robot turning on the spot (a turn
    keeps every point's elevation, so the clouds stay real 16-ring scans)."""
    xyz = as_points(XT16).xyz
    xyz = xyz[~np.isnan(xyz).any(axis=1)]
    w = 0.3
    headings = w * np.arange(4) * SENSOR.scan_period
    return _stream([_turned(xyz, a) for a in headings], 0.0, w, (2.0, 0.5))


def street_boxes() -> list[tuple[float, ...]]:
    """Facades 3 m high at y = -6 and y = 7 m, trunks of 0.6 m every 8 m at y = 4.5 m, a
    parked van at 9 m."""
    boxes = [(-30.0, 60.0, -6.5, -6.0, 3.0), (-30.0, 60.0, 7.0, 7.5, 3.0)]
    boxes += [(x - 0.3, x + 0.3, 4.2, 4.8, 4.0) for x in np.arange(4.0, 60.0, 8.0)]
    return boxes + [(9.0, 14.0, -2.0, 0.5, 2.2)]


def street_scene() -> dict:
    """3 noisy clouds (N, 4) of a simulated street, planned as a batch and streamed."""
    v, w = 1.0, 0.05
    obs = box_observation(street_boxes(), v=v, w=w, sensor=SENSOR)
    rng = np.random.default_rng(0)
    clouds = []
    for r in obs.ranges:
        noisy = np.where(r > 0, r + rng.normal(0, 0.015, r.shape), 0).astype(np.float32)
        intensity = np.where(noisy > 0, rng.integers(1, 120, r.shape), 0).astype(np.uint8)
        clouds.append(Scan(noisy, intensity, obs.geometry).points()[:, :4])
    plans = _stream(clouds, v, w, (12.0, 2.0))
    for name in GENERATORS:
        plans[f"{name}/batch"] = Planner(name).plan_clouds(clouds, (v, w), (12.0, 4.0))
    return plans


def campus_scans(n: int = 5) -> list[Scan]:
    """``n`` simulated VLP-16 scans along a sidewalk of a small procedural campus, with people."""
    m = generate_campus(CampusConfig(size_m=(80.0, 80.0)), seed=0)
    # The flat lawns and constant materials of the scenes the golden was made in (the rough
    # lawns and per-world materials draw from generators of their own, so the rest is as then).
    flat = SceneConfig(
        grass_height=0.0, grass_roughness=0.0, blade_density=0.0, refl_world_spread=0.0
    )
    scene = build_scene(m, flat, seed=0)
    cells = np.argwhere(m.classes == Cls.SIDEWALK)
    start = m.frame.cell_centre(cells[len(cells) // 3])
    rng = np.random.default_rng(3)
    people = np.column_stack([start + rng.normal(0, 4, (6, 2)), np.full(6, 0.25), np.full(6, 1.7)])
    lidar = Lidar(SENSOR)
    yaw = 0.3 + CAMPUS_W * np.arange(n) * SENSOR.scan_period  # turning at CAMPUS_V, CAMPUS_W
    x = start[0] + CAMPUS_V / CAMPUS_W * (np.sin(yaw) - np.sin(yaw[0]))
    y = start[1] - CAMPUS_V / CAMPUS_W * (np.cos(yaw) - np.cos(yaw[0]))
    return [
        lidar.scan(scene, np.array(pose), people, np.random.default_rng(i))
        for i, pose in enumerate(zip(x, y, yaw, strict=True))
    ]


def campus_scene() -> dict:
    """5 simulated scans as N x 5 clouds (with ring field), streamed, truncating blocked paths."""
    clouds = [s.points() for s in campus_scans()]
    cfg = PlannerConfig(truncate_blocked=True)
    return _stream(clouds, CAMPUS_V, CAMPUS_W, (6.0, 5.0), cfg)


def wall_scene() -> dict:
    """An observation (no clouds) of a wall 4 m ahead: every straight path blocked."""
    obs = box_observation([(4.0, 4.3, -25.0, 25.0, 2.0)], v=0.5, sensor=SENSOR)
    cfg = PlannerConfig(truncate_blocked=True)
    return {name: Planner(name, config=cfg).plan(obs, goal=(8.0, 0.0)) for name in GENERATORS}


SCENES = {"xt16": xt16_scene, "street": street_scene, "campus": campus_scene, "wall": wall_scene}


def flatten(scene: str, plans: dict) -> dict[str, np.ndarray]:
    """The golden's arrays of a scene's plans, keyed ``scene/plan/field``."""
    out = {}
    for key, plan in plans.items():
        base = f"{scene}/{key}/"
        for f in FIELDS:
            out[base + f] = np.asarray(getattr(plan, f))
        out[base + "status"] = np.array(plan.status)
        out[base + "chosen"] = np.array(-1 if plan.chosen is None else plan.chosen)
        nxt = plan.next_waypoint
        out[base + "next_waypoint"] = np.full(2, np.nan) if nxt is None else nxt
    return out


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    arrays = {}
    for scene, make in SCENES.items():
        arrays.update(flatten(scene, make()))
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **arrays)
    print(f"{GOLDEN}: {len(arrays)} arrays", file=sys.stderr)


if __name__ == "__main__":
    main()
