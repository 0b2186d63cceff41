"""Dataset builder: worlds -> drives -> scans -> ground truth -> shards, in parallel over worlds.

``build_dataset`` is what ``mtgnav data synth`` (procedural campuses) and ``mtgnav data build``
(a user's map, split into areas) call. Each world is simulated independently from its own seed,
so the result is the same for a seed whatever the number of worker processes, and whether
they are local processes or Ray tasks on a cluster (``executor="ray"``, ``data/ray_build.py``).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import mtgnav
from mtgnav import seeds
from mtgnav._io import atomic_write_json, writable_dir
from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.data.format import (
    FORMAT,
    VERSION,
    DatasetError,
    WorldRecord,
    finished_shard,
    manifest_id,
    read_manifest,
    settings_hash,
    split_worlds,
    write_shard,
)
from mtgnav.groundtruth import GroundTruthConfig, GroundTruthPlanner
from mtgnav.sensors.lidar import Lidar, LidarConfig
from mtgnav.simulation.drive import RobotConfig, drive
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import SemanticMap, to_robot_frame
from mtgnav.world.localgrid import LocalGridConfig
from mtgnav.world.people import Crowd, PeopleConfig
from mtgnav.world.procedural import CampusConfig, generate_campus
from mtgnav.world.scene import SceneConfig, build_scene

log = logging.getLogger(__name__)


# Bounds of the counts a build may ask for (from the command line or a config), checked before
# anything is generated.
MAX_FRAMES_PER_WORLD = 100_000  # lidar frames driven per world
MAX_WORLDS = 100_000  # --worlds of `data synth`
MAX_AREAS = 10_000  # --areas of `data build`
MAX_WORKERS = 256  # --workers (processes)


@dataclass
class DatasetConfig:
    """Every setting that decides a dataset's content; saved in its manifest.

    ``task`` (what the ground truth is: K, waypoints, horizon, field of view, profile, robot
    radius) and ``sensor`` (the lidar and odometry the robot records) are the specs every
    consumer of the dataset (models, peers, figures, the planner) reads back from the manifest.
    """

    task: TaskSpec = field(default_factory=TaskSpec)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    campus: CampusConfig = field(default_factory=CampusConfig)
    people: PeopleConfig = field(default_factory=PeopleConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    groundtruth: GroundTruthConfig = field(default_factory=GroundTruthConfig)
    grid: LocalGridConfig = field(default_factory=LocalGridConfig)
    frames_per_world: int = 200
    sample_stride: int = 2  # lidar frames between consecutive samples (2: 1 m apart at 1.5 m/s)
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    seed: int = 0
    # [m] each world's lidar sits at a height drawn uniformly from this range (robots differ);
    # None: always ``sensor.mount_height``. The manifest keeps the nominal ``sensor``.
    mount_height_range: tuple[float, float] | None = (0.4, 1.0)

    def __post_init__(self) -> None:
        if self.mount_height_range is not None:
            mh = self.mount_height_range
            if len(mh) != 2 or not 0 < mh[0] <= mh[1] < 100:
                raise ConfigError(
                    "DatasetConfig.mount_height_range must be (lo, hi) with 0 < lo <= hi < 100 m "
                    f"or null, got {mh}"
                )
            self.mount_height_range = (float(mh[0]), float(mh[1]))
        if not 1 <= self.frames_per_world <= MAX_FRAMES_PER_WORLD:
            raise ConfigError(
                f"DatasetConfig.frames_per_world must lie in 1..{MAX_FRAMES_PER_WORLD:,} (the "
                f"bound), got {self.frames_per_world:,}"
            )
        if self.sample_stride < 1:
            raise ConfigError(f"DatasetConfig.sample_stride must be >= 1, got {self.sample_stride}")
        if any(f < 0 for f in self.split) or abs(sum(self.split) - 1.0) > 1e-6:
            raise ValueError(f"split fractions must be >= 0 and sum to 1, got {self.split}")
        self.robot.check_sensor(self.sensor)
        self.groundtruth.check_task(self.task)


@dataclass(frozen=True)
class WorldSpec:
    """One unit of work: a procedural campus (``map_path`` None) or an area of a user's map.

    ``area`` = (xmin, ymin, xmax, ymax) in the map frame restricts where the robot drives;
    ``context`` (the area and its guard bands, see ``area_specs``) is all of the map that the
    world keeps: the scene the lidar sees, the ground-truth planner's map and the stored map.
    """

    name: str
    seed: int
    map_path: str | None = None
    map_kwargs: tuple[tuple[str, Any], ...] = ()
    area: tuple[float, float, float, float] | None = None
    context: tuple[float, float, float, float] | None = None


EXECUTORS = ("local", "ray")  # where build_dataset runs the worlds: a process pool, a Ray cluster

# What the ground truth's view rule (``groundtruth.paths.view_mask``) changed, per world.
_VIEW_STATS = ("view_dropped_paths", "view_changed_frames", "view_emptied_frames")


def world_seed(base: int, index: int) -> int:
    """Independent, reproducible seed of world ``index`` of a dataset seeded ``base``."""
    return seeds.world_seed(base, index, "dataset")


def world_mount_height(cfg: DatasetConfig, seed: int) -> float:
    """Lidar mount height [m] of the world seeded ``seed``: drawn from ``mount_height_range``
    by a generator of its own (the world's other draws stay as they were), else nominal."""
    if cfg.mount_height_range is None:
        return float(cfg.sensor.mount_height)
    lo, hi = cfg.mount_height_range
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6D6F756E]))
    return float(rng.uniform(lo, hi))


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

    frames, paths, unreachable, raw_counts = [], [], 0, []
    view = dict.fromkeys(_VIEW_STATS, 0)
    for i in range(sensor.n_scans - 1, len(dr.lidar_t), cfg.sample_stride):
        if len(frames) == cfg.frames_per_world:
            break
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
        stats={"unreachable_frames": unreachable, "raw_paths": int(sum(raw_counts)), **view},
    )


def _load_spec_world(spec: WorldSpec, cfg: DatasetConfig, full_map: SemanticMap | None = None):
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


def crop_to_box(world: SemanticMap, box: tuple[float, float, float, float]) -> SemanticMap:
    """The cells of ``world`` inside ``box`` = (xmin, ymin, xmax, ymax), whose edges lie on cell
    edges (as ``area_specs`` makes them)."""
    r0, c0 = np.rint(world.frame.to_grid(np.array(box[:2]))).astype(int)
    r1, c1 = np.rint(world.frame.to_grid(np.array(box[2:]))).astype(int)
    origin = world.frame.from_grid(np.array([r0, c0]))
    return SemanticMap(
        world.classes[r0:r1, c0:c1].copy(), world.resolution, tuple(origin), world.name
    )


def restrict_to_area(world: SemanticMap, area: tuple[float, float, float, float]) -> SemanticMap:
    """Copy of ``world`` with every cell outside ``area`` marked unknown (for route planning)."""
    xmin, ymin, xmax, ymax = area
    centres = world.frame.centres()
    inside = (
        (centres[..., 0] >= xmin)
        & (centres[..., 0] < xmax)
        & (centres[..., 1] >= ymin)
        & (centres[..., 1] < ymax)
    )
    classes = np.where(inside, world.classes, 0).astype(np.uint8)
    return SemanticMap(classes, world.resolution, world.origin, f"{world.name}[area]")


def _build_one(
    args: tuple[WorldSpec, dict[str, Any], str, str], full_map: SemanticMap | None = None
) -> dict[str, Any]:
    """Build (or keep, when finished) one world's shard; its manifest entry."""
    spec, cfg_dict, out, settings_id = args
    cfg = from_dict(DatasetConfig, cfg_dict)
    path = Path(out) / "worlds" / f"{spec.name}.h5"
    entry = finished_shard(path, settings_id)
    if entry is None:
        world, drive_map = _load_spec_world(spec, cfg, full_map)
        rec = simulate_world(world, spec.name, spec.seed, cfg, drive_map)
        try:
            entry = write_shard(rec, path, settings_id)
        except OSError as e:  # a full disk, a folder gone read-only: one message, nothing half
            raise DatasetError(
                f"{path}: cannot write the shard ({e.strerror or e}); nothing of it was kept. "
                "Free space (or fix the folder) and rerun the same command: finished worlds "
                "are kept"
            ) from e
    # A restored shard's sidecar lacks these; set them alike so a resumed build's manifest
    # equals an uninterrupted one's.
    entry["source"] = spec.map_path or "procedural"
    entry.pop("area", None)
    entry.pop("context", None)
    if spec.area is not None:
        entry["area"] = list(spec.area)
    if spec.context is not None:
        entry["context"] = list(spec.context)
    return entry


def _worker_init() -> None:
    # One process per world: keep each process single-threaded.
    import numba

    numba.set_num_threads(1)


def build_dataset(
    cfg: DatasetConfig,
    specs: list[WorldSpec],
    out: str | Path,
    workers: int | None = None,
    extra: dict[str, Any] | None = None,
    progress: bool = True,
    executor: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Build (or resume) a dataset of ``specs`` into ``out``; returns the manifest.

    Shards already finished with the same settings are kept; a folder built with other
    settings is refused rather than mixed. The manifest is written last, atomically.
    ``executor``: "local" (a process pool of ``workers``) or "ray" (one task per world on the
    Ray cluster at ``address``, see ``data/ray_build.py``); both give the same dataset and id.
    """
    out = Path(out)
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if address is not None and executor != "ray":
        raise ConfigError(f"--address {address}: a Ray cluster's address needs --executor ray")
    if not specs:
        raise ConfigError(f"{out}: no worlds to build (ask for at least one world or area)")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers {workers:,} must lie in 1..{MAX_WORKERS} (the bound)")
    settings = to_dict(cfg) | ({"source": extra} if extra else {})
    sid = settings_hash(settings)
    if (out / "manifest.json").exists():
        _check_rerun(out, sid, specs)
    if executor == "ray":
        from mtgnav.data.ray_build import import_ray

        import_ray()  # a missing extra fails here, before anything is built
    writable_dir(out / "worlds", what="--out")
    # Ray tasks run on other nodes: the path they write to must not depend on their cwd.
    where = str(out.resolve()) if executor == "ray" else str(out)
    jobs = [(s, to_dict(cfg), where, sid) for s in specs]
    entries: list[dict[str, Any]] = []
    # The bar (with total and ETA) is closed on an error too, so the error gets its own line;
    # a worker's error ends the pool (terminate), finished shards stay for the rerun.
    with tqdm(total=len(jobs), desc="worlds", unit="world", disable=not progress) as bar:
        if executor == "ray":
            from mtgnav.data.ray_build import run_on_ray

            for entry in run_on_ray(jobs, address, workers):
                entries.append(entry)
                bar.update()
        elif (processes := max(1, min(workers or os.cpu_count() or 1, len(specs)))) == 1:
            for job in jobs:
                entries.append(_build_one(job))
                bar.update()
        else:
            # spawn, not fork: forking a process whose numba/OpenMP threads already ran can
            # deadlock.
            ctx = mp.get_context("spawn")
            with ctx.Pool(processes, initializer=_worker_init) as pool:
                for entry in pool.imap_unordered(_build_one, jobs):
                    entries.append(entry)
                    bar.update()
    entries.sort(key=lambda e: e["name"])
    empty = [e["name"] for e in entries if e["n_samples"] == 0]
    splits = split_worlds([e["name"] for e in entries if e["n_samples"] > 0], cfg.split, cfg.seed)
    missing = [k for k in ("train", "val", "test") if not splits[k]]
    if missing:
        log.warning(
            "%s: %d world(s) with samples give no %s split (every split needs its own worlds: "
            "build 3 or more); training without a val split keeps no best checkpoint",
            out,
            len(entries) - len(empty),
            " and no ".join(missing),
        )
    man = make_manifest(cfg, settings, sid, entries, splits)
    atomic_write_json(out / "manifest.json", man)
    return man


def make_manifest(
    cfg: DatasetConfig,
    settings: dict[str, Any],
    sid: str,
    entries: list[dict[str, Any]],
    splits: dict[str, list[str]],
) -> dict[str, Any]:
    """The manifest of a dataset of ``entries`` (shard records, sorted by name) and ``splits``
    built with ``cfg``, its id included; every builder (procedural, map areas, bags) writes it."""
    geometry = cfg.sensor.geometry()
    man = {
        "format": FORMAT,
        "version": VERSION,
        "mtgnav_version": mtgnav.__version__,
        "settings": settings,
        "settings_id": sid,
        "task": to_dict(cfg.task),
        "sensor": to_dict(cfg.sensor),
        "lidar": {
            "elevations": geometry.elevations.tolist(),
            "azimuths_first_last_count": [
                float(geometry.azimuths[0]),
                float(geometry.azimuths[-1]),
                len(geometry.azimuths),
            ],
        },
        "worlds": entries,
        "splits": splits,
        "counts": {
            "worlds": len(entries),
            "samples": int(sum(e["n_samples"] for e in entries)),
            "scans": int(sum(e["n_scans"] for e in entries)),
            "gt_paths": int(sum(e["n_gt_paths"] for e in entries)),
            "unreachable_frames": int(sum(e["stats"]["unreachable_frames"] for e in entries)),
            **{
                k: int(sum(e["stats"].get(k, 0) for e in entries))
                for k in ("raw_paths", *_VIEW_STATS)
            },
            "bytes": int(sum(e["bytes"] for e in entries)),
            "empty_worlds": [e["name"] for e in entries if e["n_samples"] == 0],
            **{f"{k}_samples": _split_samples(entries, v) for k, v in splits.items()},
        },
    }
    man["id"] = manifest_id(man)
    return man


def _check_rerun(out: Path, sid: str, specs: list[WorldSpec]) -> None:
    """Refuse to rebuild ``out`` with other settings or other worlds (which would silently
    resize the dataset and redraw its splits); the same command resumes or is a no-op."""
    old = read_manifest(out)
    if old.get("settings_id") != sid:
        raise DatasetError(
            f"{out}: already holds a dataset built with other settings "
            f"(settings id {old.get('settings_id')} vs {sid}); choose another --out"
        )
    had = [w["name"] for w in old["worlds"]]
    want = sorted(s.name for s in specs)
    if had != want:
        raise DatasetError(
            f"{out}: already holds a dataset of {len(had)} worlds; this build asks for "
            f"{len(want)} ({', '.join(sorted(set(want) ^ set(had))[:3])} ... differ), which would "
            "change its size and redraw its splits; rerun with the same --worlds/--areas or "
            "choose another --out"
        )


def _split_samples(entries: list[dict[str, Any]], names: list[str]) -> int:
    return int(sum(e["n_samples"] for e in entries if e["name"] in names))


def _multiple_of(value: float, unit: float) -> float:
    """``value`` if it is a whole multiple of ``unit``, else the nearest multiple (>= unit)."""
    factor = value / unit
    if abs(factor - round(factor)) <= 1e-6 * max(factor, 1.0) and round(factor) >= 1:
        return value
    return max(1, round(factor)) * unit


def fit_to_map(cfg: DatasetConfig, map_resolution: float) -> DatasetConfig:
    """``cfg`` with the ground-truth and route planning resolutions made whole multiples of
    ``map_resolution`` (the planners coarsen the map by an integer factor): a 0.5 m/pixel map
    plans at 0.5 m instead of failing on the default 0.2 m. Logs what it changed."""
    import dataclasses

    changes = {}
    for section in ("groundtruth", "robot"):
        sub = getattr(cfg, section)
        old = getattr(sub, "planning_resolution", None)
        if old is None:
            continue
        new = _multiple_of(float(old), float(map_resolution))
        if new != old:
            changes[section] = dataclasses.replace(sub, planning_resolution=new)
            log.info(
                "%s.planning_resolution %g m -> %g m, a multiple of the map's %g m/pixel "
                "(set it with --set %s.planning_resolution=...)",
                section,
                old,
                new,
                map_resolution,
                section,
            )
    return dataclasses.replace(cfg, **changes) if changes else cfg


def synth_specs(n_worlds: int, seed: int) -> list[WorldSpec]:
    """Specs of ``n_worlds`` procedural campuses."""
    if n_worlds < 1:
        raise ConfigError(f"--worlds {n_worlds}: build at least 1 world (3 or more for splits)")
    if n_worlds > MAX_WORLDS:
        raise ConfigError(f"--worlds {n_worlds:,} exceeds the bound {MAX_WORLDS:,}")
    return [WorldSpec(f"campus-{i:04d}", world_seed(seed, i)) for i in range(n_worlds)]


AREA_MARGIN = 5.0  # [m] added to the task's horizon for the guard bands between areas
MIN_AREA_SIZE = 10.0  # [m] the narrowest area a robot is asked to drive in


def _area_grid(cells: np.ndarray, g: int, n_areas: int) -> tuple[np.ndarray, np.ndarray]:
    """(nx, ny) with nx * ny = n_areas whose areas have the largest smallest side, and that
    side along x and y in cells, for a map of ``cells`` (2,) and guard bands of ``g`` cells."""
    grids = [np.array([nx, n_areas // nx]) for nx in range(1, n_areas + 1) if n_areas % nx == 0]
    sides = [(cells - (n - 1) * g) // n for n in grids]
    best = max(range(len(grids)), key=lambda k: (sides[k].min(), -abs(grids[k][0] - grids[k][1])))
    return grids[best], sides[best]


def area_layout(
    extent: tuple[float, float, float, float], resolution: float, n_areas: int, guard: float
) -> list[tuple[float, float, float, float]]:
    """``n_areas`` boxes (xmin, ymin, xmax, ymax) in a grid of nx x ny over a map ``extent`` =
    (xmin, xmax, ymin, ymax), separated by guard bands at least ``guard`` [m] wide.

    nx * ny = n_areas, chosen to make the smallest side of an area as large as possible; box
    edges lie on cell edges; cells left over at the far edges belong to no area. Raises
    ConfigError when an area would be narrower than MIN_AREA_SIZE.
    """
    xmin, xmax, ymin, ymax = extent
    size = np.array([xmax - xmin, ymax - ymin])
    cells = np.floor(size / resolution + 1e-6).astype(int)  # (2,) along x, y
    g = int(np.ceil(guard / resolution - 1e-6))
    smallest = int(np.ceil(MIN_AREA_SIZE / resolution - 1e-6))
    grid, side = _area_grid(cells, g, n_areas)
    if side.min() < smallest:
        fits = [n for n in range(1, n_areas) if _area_grid(cells, g, n)[1].min() >= smallest]
        raise ConfigError(
            f"--areas {n_areas}: a {size[0]:.0f} m x {size[1]:.0f} m map has no room for "
            f"{n_areas} areas of at least {MIN_AREA_SIZE:.0f} m with {g * resolution:.1f} m "
            f"guard bands between them; it fits {max(fits, default=0)}"
        )
    corner = np.array([xmin, ymin])
    boxes = []
    for j in range(grid[1]):
        for i in range(grid[0]):
            lo = np.array([i, j]) * (side + g)  # cells from the corner
            (x0, y0), (x1, y1) = corner + lo * resolution, corner + (lo + side) * resolution
            boxes.append((float(x0), float(y0), float(x1), float(y1)))
    return boxes


def area_specs(
    map_path: str,
    world: SemanticMap,
    n_areas: int,
    seed: int,
    map_kwargs: dict[str, Any],
    task: TaskSpec,
) -> list[WorldSpec]:
    """Split a user's map into ``n_areas`` areas, one spec each, with guard bands between them.

    The bands, task.horizon + AREA_MARGIN wide, belong to no area and so to no split: a robot
    drives inside its area, and every ground-truth waypoint lies within the horizon of it, so no
    frame's paths reach another area (of another split). Each world keeps its area plus the
    guard bands around it (``WorldSpec.context``), never a cell of another area, for the scene,
    the ground-truth planner and the stored map.
    """
    if n_areas < 1:
        raise ConfigError(f"--areas {n_areas}: split the map into at least 1 area (3 for splits)")
    if n_areas > MAX_AREAS:
        raise ConfigError(f"--areas {n_areas:,} exceeds the bound {MAX_AREAS:,}")
    guard = task.horizon + AREA_MARGIN
    xmin, xmax, ymin, ymax = world.extent
    stem = Path(map_path).stem
    specs = []
    for i, area in enumerate(area_layout(world.extent, world.resolution, n_areas, guard)):
        a = np.array(area)
        context = np.concatenate(
            [np.maximum(a[:2] - guard, [xmin, ymin]), np.minimum(a[2:] + guard, [xmax, ymax])]
        )
        # Guard bands are whole cells, so the context ends on a cell edge too.
        context = world.frame.from_grid(np.rint(world.frame.to_grid(context.reshape(2, 2))))
        specs.append(
            WorldSpec(
                f"{stem}-area{i:02d}",
                world_seed(seed, i),
                str(Path(map_path).resolve()),
                tuple(sorted(map_kwargs.items())),
                tuple(float(v) for v in area),
                tuple(float(v) for v in context.ravel()),
            )
        )
    return specs
