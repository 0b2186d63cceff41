"""One world simulated: a robot driven through it, its scans, odometry and ground truth
(``simulate_world``), and the world a spec stands for (a campus, or an area of a user's map)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mtgnav.data.areas import crop_to_box, restrict_to_area
from mtgnav.data.config import DatasetConfig, WorldSpec, world_mount_height
from mtgnav.data.format import WorldRecord
from mtgnav.groundtruth import GroundTruthPlanner
from mtgnav.sensors.lidar import Lidar
from mtgnav.simulation.drive import drive
from mtgnav.world.campus import generate_campus
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap, to_robot_frame
from mtgnav.world.people import Crowd
from mtgnav.world.scene import Scene, build_scene

# What the ground truth's view rule (``groundtruth.paths.view_mask``) changed, per world.
VIEW_STATS = ("view_dropped_paths", "view_changed_frames", "view_emptied_frames")
# Samples dropped because one of their scans was taken from a pose inside a solid, per world.
SOLID_STAT = "solid_pose_samples"
# Map classes whose cells are solid from the ground up (a tree's trunk: see ``solid_poses``).
SOLID_CLASSES = (Cls.BUILDING, Cls.BUSH, Cls.OBSTACLE)


def solid_poses(world: SemanticMap, scene: Scene, poses: np.ndarray) -> np.ndarray:
    """(N,) True where a map-frame pose (N, 3) stands inside a solid: a BUILDING, BUSH or
    OBSTACLE cell, or a tree's trunk (a TREE cell with a solid column); poses off the map are
    not inside one. A scan from there sees the inside of the solid (all zeros)."""
    rc = world.frame.world_to_cell(np.asarray(poses, dtype=np.float64)[:, :2])
    inside = world.frame.contains(rc)
    out = np.zeros(len(rc), dtype=bool)
    r, c = rc[inside, 0], rc[inside, 1]
    cls = world.classes[r, c]
    trunk = (cls == Cls.TREE) & (scene.solid_top[r, c] > scene.ground_z[r, c])
    out[inside] = np.isin(cls, SOLID_CLASSES) | trunk
    return out


def occlusion_share(ranges: np.ndarray, geometry, gt: np.ndarray) -> float:
    """Share of ground-truth waypoints (G, T, 2) hidden from the newest scan (R, W).

    A waypoint counts as hidden when the near-horizontal rings (|elevation| <= 1 degree) return
    closer than it along its bearing: something stands between the sensor and that point.
    """
    rings = np.abs(geometry.elevations) <= np.deg2rad(1.01)
    r = ranges[rings]
    r = np.where(r > 0, r * np.cos(geometry.elevations[rings])[:, None], np.inf).min(axis=0)
    pts = gt.reshape(-1, 2)
    bearing = np.arctan2(pts[:, 1], pts[:, 0])
    dist = np.hypot(pts[:, 0], pts[:, 1])
    az = geometry.azimuths
    col = np.clip(np.searchsorted(az, bearing), 0, len(az) - 1)
    return float(np.mean(r[col] < dist - 0.5))


def simulate_world(
    world: SemanticMap,
    name: str,
    seed: int,
    cfg: DatasetConfig,
    drive_map: SemanticMap | None = None,
) -> WorldRecord:
    """Drive a robot through ``world`` and record scans, odometry and ground-truth samples.

    ``drive_map`` (default ``world``) is where routes may go (an area of a user's map, whose
    ``world`` is the area's context: see ``area_specs``).
    """
    task = cfg.task
    # This robot's lidar: the nominal sensor at the world's mount height (drive and lidar alike).
    height = world_mount_height(cfg, seed)
    sensor = replace(cfg.sensor, mount_height=height)
    world.require_traversable(task.profile)
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, 2**31 - 1, size=4)
    crowd = Crowd.spawn(world, cfg.people, int(seeds[0]))
    scene = build_scene(world, cfg.scene, int(seeds[1]))
    m_frames = cfg.frames_per_world * cfg.sample_stride + sensor.n_scans
    n_frames = int(m_frames * 1.3) + 10
    dr = drive(drive_map or world, cfg.robot, sensor, task, n_frames, int(seeds[2]))
    planner = GroundTruthPlanner(world, task, cfg.groundtruth)

    # A sample whose newest or an older scan was taken from inside a solid is dropped.
    in_solid = solid_poses(world, scene, dr.lidar_poses)
    frames, paths, unreachable, raw_counts, solid = [], [], 0, [], 0
    view = dict.fromkeys(VIEW_STATS, 0)
    for i in range(sensor.n_scans - 1, len(dr.lidar_t), cfg.sample_stride):
        if len(frames) == cfg.frames_per_world:
            break
        if in_solid[i - sensor.n_scans + 1 : i + 1].any():
            solid += 1
            continue
        gt = planner.plan(dr.lidar_poses[i])
        view["view_dropped_paths"] += gt.dropped
        view["view_changed_frames"] += int(gt.changed)
        if len(gt.paths) == 0:
            unreachable += 1
            view["view_emptied_frames"] += int(gt.dropped > 0)
            continue
        frames.append(i)
        paths.append(gt.paths.astype(np.float32))
        raw_counts.append(len(gt.raw_paths))

    lidar = Lidar(sensor, cfg.lidar)
    geometry = lidar.geometry
    needed = sorted({i - j for i in frames for j in range(sensor.n_scans)})
    scan_of = {f: k for k, f in enumerate(needed)}
    lidar_rng = np.random.default_rng(int(seeds[3]))
    r_, w_ = geometry.shape
    ranges = np.zeros((len(needed), r_, w_), np.float32)
    intensity = np.zeros((len(needed), r_, w_), np.uint8)
    for k, f in enumerate(needed):
        t = float(dr.lidar_t[f])
        scan = lidar.scan(scene, dr.lidar_poses[f], crowd.cylinders(t), lidar_rng, stamp=t)
        ranges[k], intensity[k] = scan.ranges, scan.intensity

    sample_scans = np.array(
        [[scan_of[i - j] for j in reversed(range(sensor.n_scans))] for i in frames], np.int64
    ).reshape(-1, sensor.n_scans)
    last_odom = np.searchsorted(dr.odom_t, dr.lidar_t[frames], side="right") - 1
    sample_odom = last_odom[:, None] + np.arange(-sensor.n_velocities + 1, 1)[None, :]
    if len(frames) and sample_odom.min() < 0:
        raise RuntimeError(
            f"{name}: fewer than {sensor.n_velocities} odometry readings before a scan"
        )
    occl, people = [], []
    for i, p in zip(frames, paths, strict=True):
        occl.append(occlusion_share(ranges[scan_of[i]], geometry, p))
        cyl = crowd.cylinders(float(dr.lidar_t[i]))
        rel = to_robot_frame(cyl[:, :2], dr.lidar_poses[i]) if len(cyl) else np.zeros((0, 2))
        in_fov = (np.hypot(*rel.T) < task.horizon) & (
            np.abs(np.arctan2(rel[:, 1], rel[:, 0])) <= task.half_fov
        )
        people.append(int(in_fov.sum()))
    counts = [len(p) for p in paths]
    return WorldRecord(
        name=name,
        seed=seed,
        world=world,
        scan_ranges=ranges,
        scan_intensity=intensity,
        scan_stamp=dr.lidar_t[needed].astype(np.float64),
        scan_pose=dr.lidar_poses[needed].astype(np.float64),
        odom_stamp=dr.odom_t.astype(np.float64),
        odom=dr.odom.astype(np.float32),
        sample_scans=sample_scans,
        sample_odom=sample_odom,
        sample_pose=dr.lidar_poses[frames].astype(np.float64).reshape(-1, 3),
        gt_offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        gt_paths=(np.concatenate(paths) if paths else np.zeros((0, task.n_waypoints, 2))).astype(
            np.float32
        ),
        sample_occlusion=np.array(occl, np.float32),
        sample_people=np.array(people, np.int32),
        sample_mount_height=np.full(len(frames), height, np.float32),
        stats={
            "unreachable_frames": unreachable,
            "raw_paths": int(sum(raw_counts)),
            SOLID_STAT: solid,
            **view,
        },
    )


def load_spec_world(spec: WorldSpec, cfg: DatasetConfig, full_map: SemanticMap | None = None):
    """(world, drive_map) of a spec: a campus, or an area's context and the area itself.

    ``full_map``: the spec's map already loaded (shipped to a Ray task), else read from
    ``spec.map_path``."""
    if spec.map_path is None:
        world = generate_campus(cfg.campus, spec.seed)
        return world, None
    if full_map is None:
        from mtgnav.world.io import colour_warning_given, load_map

        colour_warning_given(spec.map_path)  # the command warned when it loaded the map first
        full_map = load_map(spec.map_path, **dict(spec.map_kwargs))
    world = crop_to_box(full_map, spec.context)
    return world, restrict_to_area(world, spec.area)
