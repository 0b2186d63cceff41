"""What decides a dataset's content (``DatasetConfig``), one unit of work (``WorldSpec``), the
bounds of a build, and the per-world seed and mount height every builder derives from them."""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mtgnav import seeds
from mtgnav.config import ConfigError
from mtgnav.groundtruth import GroundTruthConfig
from mtgnav.simulation.drive import RobotConfig
from mtgnav.simulation.settings import WorldConfig
from mtgnav.world.localgrid import LocalGridConfig

log = logging.getLogger(__name__)


# Bounds of the counts a build may ask for (from the command line or a config), checked before
# anything is generated.
MAX_FRAMES_PER_WORLD = 100_000  # lidar frames driven per world
MAX_WORLDS = 100_000  # --worlds of `data synth`
MAX_AREAS = 10_000  # --areas of `data build`
MAX_WORKERS = 256  # --workers (processes)


@dataclass
class DatasetConfig(WorldConfig):
    """Every setting that decides a dataset's content; saved in its manifest.

    The world settings (``WorldConfig``: task, sensor, campus, people, scene, lidar) come first:
    ``task`` (what the ground truth is: K, waypoints, horizon, field of view, profile, robot
    radius) and ``sensor`` (the lidar and odometry the robot records) are the specs every
    consumer of the dataset (models, peers, figures, the planner) reads back from the manifest,
    and the navigation benchmark raises a dataset's worlds with all six. Then how the data robot
    drives, the ground truth and local grid, and the sampling.
    """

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
        super().__post_init__()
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
            raise ConfigError(
                f"DatasetConfig.split fractions must be >= 0 and sum to 1, got {self.split}"
            )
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

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ConfigError(f"WorldSpec.name must be a file name (no '/'), got {self.name!r}")
        if not 0 <= self.seed < 2**64:
            raise ConfigError(f"WorldSpec.seed must lie in 0..2**64-1, got {self.seed}")
        for name in ("area", "context"):
            box = getattr(self, name)
            if box is not None and (len(box) != 4 or not (box[0] < box[2] and box[1] < box[3])):
                raise ConfigError(
                    f"WorldSpec.{name} must be (xmin, ymin, xmax, ymax) with min < max, got {box}"
                )


def world_seed(base: int, index: int) -> int:
    """Independent, reproducible seed of world ``index`` of a dataset seeded ``base``."""
    return seeds.world_seed(base, index, "dataset")


def pin_mount_height(
    data: dict[str, Any], given: set[str], in_file: set[str] | frozenset[str] = frozenset()
) -> dict[str, Any]:
    """``data`` (a DatasetConfig as plain data) with the mount height a user gave simulated.

    ``given``: the dotted keys set on the command line (``--set``); ``in_file``: those of the
    ``--config`` file. A ``sensor.mount_height`` given without ``mount_height_range`` turns the
    range off, so every world is simulated at that height (a command-line height wins over a
    file's range); both given on the command line (the range not null) conflict, and a
    ConfigError says so rather than one silently overriding the other. A file that holds both
    (a saved config) is taken as it is: the range decides, the height is the nominal one.
    """
    if "sensor.mount_height" in given:
        if "mount_height_range" in given and data.get("mount_height_range") is not None:
            raise ConfigError(
                f"sensor.mount_height={data['sensor']['mount_height']} and mount_height_range="
                f"{list(data['mount_height_range'])} conflict: with a range each world draws "
                "its own height from it. Set mount_height_range=null to simulate "
                f"{data['sensor']['mount_height']} m in every world, or give only the range"
            )
    elif not ("sensor.mount_height" in in_file and "mount_height_range" not in in_file):
        return data
    rng = data.get("mount_height_range")
    if rng is not None:
        log.info(
            "sensor.mount_height=%s given: every world is simulated at it (mount_height_range "
            "%s is off)",
            data["sensor"]["mount_height"],
            list(rng),
        )
    return data | {"mount_height_range": None}


def world_mount_height(cfg: DatasetConfig, seed: int) -> float:
    """Lidar mount height [m] of the world seeded ``seed``: drawn from ``mount_height_range``
    by a generator of its own (the world's other draws stay as they were), else nominal."""
    if cfg.mount_height_range is None:
        return float(cfg.sensor.mount_height)
    lo, hi = cfg.mount_height_range
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6D6F756E]))
    return float(rng.uniform(lo, hi))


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
