"""The world a navigating robot drives in: map, 3D scene, solid obstacles, pedestrians, pairs.

A ``NavWorld`` holds what the simulation knows and the robot never sees: the semantic map (for
the non-traversable distance and its classes), the 3D scene the lidar scans, the solid
obstacles (scene columns taller than ``WorldSettings.obstacle_height`` above the ground:
buildings, bushes, hedges, tree trunks; canopies are above the robot) as a distance field for
collision checks, and a metric costmap of the robot profile (inflated by the robot radius) for
reachability and the shortest traversable path that SPL compares against. Pedestrians are a
``Crowd`` drawn per run from a seed, so that every planner meets the same people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from mtgnav.config import ConfigError, from_dict
from mtgnav.errors import MtgnavError
from mtgnav.groundtruth.planner import Costmap, build_costmap, dijkstra
from mtgnav.sensors.lidar import Lidar
from mtgnav.simulation.settings import WorldConfig
from mtgnav.world.campus import generate_campus
from mtgnav.world.grid import SemanticMap
from mtgnav.world.people import Crowd
from mtgnav.world.scene import Scene, build_scene


class NavigationError(MtgnavError, ValueError):
    """A navigation request that cannot be served (a start off the traversable ground, a goal
    that cannot be reached, no pairs in a world)."""


@dataclass
class WorldSettings(WorldConfig):
    """How worlds are raised and sensed (``WorldConfig``, the settings a dataset shares: a
    benchmark on a dataset's test worlds reads them from its manifest), plus the collision and
    search settings of navigation (lengths [m])."""

    obstacle_height: float = 0.25  # solid columns taller than this above the ground collide
    planning_resolution: float = 0.2  # reachability / shortest-path grid (nearest multiple of
    # the map's resolution)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("obstacle_height", "planning_resolution"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"WorldSettings.{name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def from_dataset(cls, settings: dict[str, Any], where: str) -> WorldSettings:
        """The settings of a dataset manifest's ``settings`` (unknown keys such as frames per
        world are the dataset's own and ignored)."""
        data = WorldConfig.part_of(settings)
        res = settings.get("groundtruth", {}).get("planning_resolution")
        if res is not None:
            data["planning_resolution"] = res
        return from_dict(cls, data, where=where)


@dataclass
class NavWorld:
    """One world prepared for navigation.

    Attributes:
        map: the true semantic map (never shown to the robot).
        scene: the 3D scene the lidar scans.
        settings: how it was raised.
        solid_clearance: (H, W) float32 distance [m] from each map cell centre to the nearest
            solid obstacle cell (0 on one).
        costmap: metric costmap (every free step costs its length) of the task's profile,
            inflated by its robot radius: where the robot centre may be on traversable ground.
        seed: the scene's seed.
    """

    map: SemanticMap
    scene: Scene
    settings: WorldSettings
    solid_clearance: np.ndarray
    costmap: Costmap
    seed: int

    @classmethod
    def build(cls, m: SemanticMap, settings: WorldSettings, seed: int) -> NavWorld:
        """Raise ``m`` into a scene (seeded) and derive the obstacle field and costmap."""
        task = settings.task
        m.require_traversable(task.profile)
        scene = build_scene(m, settings.scene, seed)
        solid = (scene.solid_top - scene.ground_z) > settings.obstacle_height
        clearance = ndimage.distance_transform_edt(~solid) * m.resolution
        clearance = np.maximum(clearance - 0.5 * m.resolution, 0.0).astype(np.float32)
        factor = max(1, round(settings.planning_resolution / m.resolution))
        cm = build_costmap(m, task.profile, task.robot_radius, factor * m.resolution, 1.0, 0.0)
        if not cm.free.any():
            raise NavigationError(
                f"{m.name}: no traversable ground for profile {task.profile!r} is "
                f"{task.robot_radius} m (the robot radius) from non-traversable ground"
            )
        return cls(m, scene, settings, clearance, cm, seed)

    def lidar(self) -> Lidar:
        """The simulated lidar of the settings' sensor."""
        return Lidar(self.settings.sensor, self.settings.lidar)

    def crowd(self, seed: int) -> Crowd:
        """The pedestrians of one run (deterministic in ``seed``)."""
        return Crowd.spawn(self.map, self.settings.people, seed)

    def solid_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance [m] (...,) from map-frame points (..., 2) to the nearest solid obstacle
        (0 off the map)."""
        rc = self.map.frame.world_to_cell(np.asarray(xy, dtype=np.float64))
        inside = self.map.frame.contains(rc)
        out = np.zeros(rc.shape[:-1], dtype=np.float32)
        out[inside] = self.solid_clearance[rc[..., 0][inside], rc[..., 1][inside]]
        return out

    def free_cell(self, xy: np.ndarray) -> tuple[int, int] | None:
        """Costmap cell (row, col) of a map-frame point when the robot centre may stand there."""
        rc = self.costmap.frame.world_to_cell(np.asarray(xy, dtype=np.float64))
        if not self.costmap.frame.contains(rc) or not self.costmap.free[rc[0], rc[1]]:
            return None
        return int(rc[0]), int(rc[1])

    def path_lengths(self, start: np.ndarray) -> np.ndarray:
        """(h, w) shortest traversable path length [m] from map-frame ``start`` (2,) to every
        costmap cell (inf where unreachable); NavigationError if the start is not free."""
        src = self.free_cell(start)
        if src is None:
            raise NavigationError(
                f"{self.map.name}: start {tuple(np.round(start, 2))} is not on traversable "
                f"ground {self.settings.task.robot_radius} m from its edge (profile "
                f"{self.settings.task.profile!r})"
            )
        cm = self.costmap
        return dijkstra(cm.cost, src, cm.resolution, np.inf).length

    def shortest_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        """Shortest traversable path length [m] from ``start`` to ``goal`` (map frame);
        NavigationError when either is off the free ground or the goal is unreachable."""
        length = self.path_lengths(start)
        dst = self.free_cell(goal)
        if dst is None or not np.isfinite(length[dst]):
            raise NavigationError(
                f"{self.map.name}: goal {tuple(np.round(goal, 2))} cannot be reached from "
                f"{tuple(np.round(start, 2))} on traversable ground (profile "
                f"{self.settings.task.profile!r}, robot radius {self.settings.task.robot_radius} m)"
            )
        return float(length[dst])


@dataclass(frozen=True)
class Pair:
    """A start pose (x, y, yaw) and goal (x, y) in the map frame, the shortest traversable path
    length between them [m], and the seed of the run's pedestrians and sensor noise."""

    world: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    shortest: float
    seed: int

    @property
    def straight(self) -> float:
        """Straight-line distance [m] from start to goal."""
        return math.dist(self.start[:2], self.goal)


def sample_pairs(
    world: NavWorld,
    n: int,
    distance: tuple[float, float],
    seed: int,
    min_clearance: float = 0.6,
    attempts: int = 50,
    edge_margin: float | None = None,
) -> list[Pair]:
    """``n`` start/goal pairs whose straight-line distance lies in ``distance`` [m] and whose goal
    is reachable from the start on traversable ground.

    Starts and goals are costmap cells with at least ``min_clearance`` [m] to non-traversable
    ground (mid-walkway) and ``edge_margin`` [m] (default: the task's horizon) to the map's
    edge, beyond which nothing is seen or planned; the start heading is uniform. Deterministic
    in ``seed``; raises NavigationError when ``attempts`` starts in a row offer no goal in
    range.
    """
    rng = np.random.default_rng(seed)
    cm = world.costmap
    ok = cm.free & (cm.clearance >= max(min_clearance, world.settings.task.robot_radius))
    margin = world.settings.task.horizon if edge_margin is None else edge_margin
    x0, x1, y0, y1 = world.map.extent
    xy = cm.frame.centres()
    ok &= (xy[..., 0] >= x0 + margin) & (xy[..., 0] <= x1 - margin)
    ok &= (xy[..., 1] >= y0 + margin) & (xy[..., 1] <= y1 - margin)
    cells = np.argwhere(ok)
    if len(cells) == 0:
        raise NavigationError(f"{world.map.name}: no cell {min_clearance} m inside a walkway")
    centres = cm.frame.cell_centre(cells)  # (C, 2)
    lo, hi = distance
    pairs: list[Pair] = []
    misses = 0
    while len(pairs) < n:
        start = centres[rng.integers(len(centres))]
        d = np.hypot(*(centres - start).T)
        cand = np.flatnonzero((d >= lo) & (d <= hi))
        length = world.path_lengths(start) if len(cand) else None
        if length is not None:
            cand = cand[np.isfinite(length[cells[cand, 0], cells[cand, 1]])]
        if len(cand) == 0:
            misses += 1
            if misses >= attempts:
                raise NavigationError(
                    f"{world.map.name}: no reachable goal {lo:g}-{hi:g} m from {attempts} random "
                    "starts in a row; the world is too small or split for these distances"
                )
            continue
        misses = 0
        g = int(cand[rng.integers(len(cand))])
        yaw = float(rng.uniform(-math.pi, math.pi))
        pairs.append(
            Pair(
                world.map.name,
                (round(float(start[0]), 3), round(float(start[1]), 3), round(yaw, 4)),
                (round(float(centres[g, 0]), 3), round(float(centres[g, 1]), 3)),
                round(float(length[cells[g, 0], cells[g, 1]]), 3),
                int(rng.integers(0, 2**31 - 1)),
            )
        )
    return pairs


def load_world_map(spec: str, settings: WorldSettings) -> SemanticMap:
    """``spec`` is a procedural campus seed (an integer) or a map file (any format
    ``world.io.load_map`` reads)."""
    try:
        seed = int(spec)
    except ValueError:
        seed = None
    if seed is not None:
        if seed < 0:
            raise NavigationError(f"--world {spec}: a campus seed is a non-negative integer")
        m = generate_campus(settings.campus, seed)
        m.name = f"campus-seed{seed}"
        return m
    from mtgnav.world.io import load_map

    if not Path(spec).exists():
        raise NavigationError(f"--world {spec!r}: neither a campus seed (an integer) nor a file")
    return load_map(spec)
