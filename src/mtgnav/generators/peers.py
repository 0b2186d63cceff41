"""Classical peers of MTG, each a ``TrajectoryGenerator`` with a config dataclass.

- ``geometric``: lidar-only map-then-plan (obstacle grid from the scans, grid Dijkstra to
  targets on the 15 m arc, K spread-out paths). Sees geometry, not semantics: a flat road looks
  free, and nothing behind an occluder is known.
- ``library``: a fixed fan of constant-curvature arcs, pruned by lidar obstacle points.
- ``straight``: K identical straight lines, a sanity row (no diversity by construction).
- ``random``: K random smooth curves within the field of view, seeded.
- ``oracle``: the frame's ground-truth paths (a ``FrameGenerator``: it needs the frame).

Every peer is built from the ``TaskSpec`` (K, waypoints T, horizon, field of view, robot radius)
and the ``SensorSpec`` (scan timing, mount height) of the data it runs on, plus a config of its
own method settings. All outputs are (K, T, 2) robot-frame waypoints, origin excluded, spread
over ``task.horizon`` metres of arc length like the ground truth (``groundtruth.paths``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mtgnav.config import ConfigError, from_dict
from mtgnav.generators.api import Generated
from mtgnav.generators.perception import (
    PerceptionConfig,
    build_obstacle_grid,
    cell_index,
    obstacle_clearance,
    scan_points,
)
from mtgnav.geometry import average_hausdorff
from mtgnav.groundtruth.paths import resample_polyline
from mtgnav.groundtruth.planner import dijkstra, string_pull, trace_path
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec, TaskSpec

if TYPE_CHECKING:
    from mtgnav.generators.frame import EvalFrame


def farthest_point_order(paths: np.ndarray, k: int, first: int) -> np.ndarray:
    """k indices (k,) into paths (N, T, 2): ``first``, then repeatedly the path farthest (max of
    the min average-Hausdorff distance) from those chosen; repeats cyclically when k > N."""
    chosen = [first]
    nearest = average_hausdorff(paths[first], paths)  # (N,)
    for _ in range(min(k, len(paths)) - 1):
        nearest[chosen] = -np.inf
        nxt = int(np.argmax(nearest))
        chosen.append(nxt)
        nearest = np.minimum(nearest, average_hausdorff(paths[nxt], paths))
    return np.array(chosen, np.int64)[np.arange(k) % len(chosen)]


def arc_fan(bearings: np.ndarray, length: float, s: np.ndarray) -> np.ndarray:
    """Points (N, S, 2) at arc lengths s (S,) [m] along constant-curvature arcs from the robot,
    tangent to x, whose chord of ``length`` [m] has the given bearings (N,) [rad].

    A circular arc of length L turning by a total angle 2b ends at bearing b, so the curvature
    is 2b / L. Written with sinc so that the straight arc (b = 0) needs no special case.
    """
    kappa = 2.0 * np.asarray(bearings, dtype=np.float64)[:, None] / length  # (N, 1)
    a = kappa * s[None, :]  # heading at s
    x = s * np.sinc(a / np.pi)
    y = s * (a / 2) * np.sinc(a / (2 * np.pi)) ** 2
    return np.stack([x, y], axis=-1)


def _waypoint_arclengths(horizon: float, n: int) -> np.ndarray:
    return horizon * np.arange(1, n + 1) / n  # (n,) origin excluded, like the ground truth


class _Peer:
    """What the registry builds a peer with: ``config_class`` from the keyword arguments."""

    config_class: type

    @classmethod
    def registered(
        cls, name: str, task: TaskSpec | None = None, sensor: SensorSpec | None = None, **kw
    ):
        """The peer registered as ``name`` for ``task`` / ``sensor`` (None: the defaults), its
        config from ``kw`` (the config's fields; others are refused naming them)."""
        cfg = from_dict(cls.config_class, kw, where=f"generator {name!r}")
        return cls(task or TaskSpec(), sensor or SensorSpec(), cfg)


# ---------------------------------------------------------------------------- geometric


@dataclass
class GeometricConfig:
    """Lidar map-then-plan peer (lengths [m]); obstacles are inflated by the task's robot radius.

    Unknown cells (no return: beyond the rings, behind occluders) are passable but mildly
    costly (``unknown_cost``), so that paths prefer ground the lidar has seen.
    """

    n_targets: int = 61  # candidate targets on the horizon, evenly spread over the view
    unknown_cost: float = 1.5  # step-cost multiplier of unobserved cells (observed free: 1)
    clearance_cost: float = 1.0  # extra multiplier at the inflation edge, fading to 0 ...
    clearance_falloff: float = 1.0  # ... this far beyond it
    lethal_cost: float = 200.0  # lethal cells stay passable at this multiplier (fallback)
    max_detour: float = 2.0  # paths longer than max_detour * horizon count as unreachable
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        if self.n_targets < 1 or self.max_detour < 1:
            raise ConfigError(
                f"GeometricConfig: need n_targets >= 1 and max_detour >= 1, got "
                f"{self.n_targets}, {self.max_detour}"
            )
        if not 1 <= self.unknown_cost <= self.lethal_cost or self.clearance_cost < 0:
            raise ConfigError(
                "GeometricConfig: need 1 <= unknown_cost <= lethal_cost and clearance_cost >= 0"
            )
        if not self.clearance_falloff > 0:
            raise ConfigError("GeometricConfig.clearance_falloff must be > 0")


class GeometricPeer(_Peer):
    """Obstacle grid from the scans, inflated costmap, one Dijkstra to all arc targets."""

    name = "geometric"
    config_class = GeometricConfig

    def __init__(self, task: TaskSpec, sensor: SensorSpec, cfg: GeometricConfig | None = None):
        self.task, self.sensor = task, sensor
        self.cfg = cfg or GeometricConfig()
        c = self.cfg
        half = task.half_fov
        bearings = np.linspace(-half, half, c.n_targets) if c.n_targets > 1 else np.zeros(1)
        self.targets = task.horizon * np.stack([np.cos(bearings), np.sin(bearings)], axis=-1)
        _, inside = cell_index(np.vstack([self.targets, [0.0, 0.0]]), c.perception.grid)
        if not inside.all():
            raise ConfigError("GeometricConfig: the perception grid must hold robot and targets")
        self._centres = c.perception.grid.frame.centres()

    def costmap(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Step-cost multipliers (H, W) and the lethal mask (H, W) of the local grid."""
        c, radius = self.cfg, self.task.robot_radius
        points = scan_points(obs, self.sensor, c.perception)
        og = build_obstacle_grid(points, c.perception, self.sensor.mount_height)
        res = c.perception.grid.resolution
        clearance = obstacle_clearance(og.obstacle | og.steep, res)
        # The robot's own footprint is never lethal: it stands there already.
        lethal = (clearance < radius) & (
            np.hypot(self._centres[..., 0], self._centres[..., 1]) > radius
        )
        fade = np.clip(1.0 - (clearance - radius) / c.clearance_falloff, 0.0, 1.0)
        cost = np.where(og.observed, 1.0, c.unknown_cost) + c.clearance_cost * fade
        return np.where(lethal, c.lethal_cost, cost), lethal

    def generate(self, obs: Observation) -> Generated:
        obs.validate(self.sensor.n_scans, self.sensor.n_velocities)  # NaN, dead scans: refused
        c, t = self.cfg, self.task
        grid = c.perception.grid
        res = grid.resolution
        cost, lethal = self.costmap(obs)
        h, w = cost.shape
        start, _ = cell_index(np.zeros(2), grid)
        si, sj = int(start) // w, int(start) % w
        search = dijkstra(cost, (si, sj), res)
        flat, _ = cell_index(self.targets, grid)
        ti, tj = flat // w, flat % w
        origin = grid.frame.to_grid(np.zeros(2))  # the robot in continuous (row, col)
        paths, ok = [], []
        for i, j in zip(ti, tj, strict=True):
            cells = trace_path(search.parent, int(i), int(j))
            # Straighten the staircase like the ground truth does (groundtruth.planner).
            rc = string_pull(cost, np.concatenate([origin[None], cells[1:] + 0.5]))
            paths.append(resample_polyline(grid.frame.from_grid(rc), t.horizon, t.n_waypoints))
            clear = not lethal[cells[:, 0], cells[:, 1]].any()
            ok.append(clear and search.length[i, j] <= c.max_detour * t.horizon)
        paths_a, ok_a = np.stack(paths), np.array(ok)
        # Score: the least cost any 8-connected path could have (octile distance, multiplier 1)
        # over the actual cost; 1 for a straight path over seen, open ground.
        di, dj = np.abs(ti - si), np.abs(tj - sj)
        octile = (np.maximum(di, dj) + (np.sqrt(2.0) - 1.0) * np.minimum(di, dj)) * res
        score = octile / np.maximum(search.cost[ti, tj], 1e-9)
        # Farthest-point spread over the reachable paths (all of them if none is), from the best.
        pool = np.flatnonzero(ok_a) if ok_a.any() else np.arange(len(paths_a))
        order = pool[farthest_point_order(paths_a[pool], t.k, int(np.argmax(score[pool])))]
        conf = np.where(ok_a[order], np.minimum(score[order], 1.0), 0.0)
        return Generated(paths_a[order], conf)


# ---------------------------------------------------------------------------- library


@dataclass
class LibraryConfig:
    """Fixed path library peer (lengths [m]): ``n_arcs`` arcs of the task's horizon whose chord
    bearings span its field of view; an arc is blocked where an obstacle cell is closer than the
    task's robot radius."""

    n_arcs: int = 41
    check_step: float = 0.1  # arc-length spacing of the collision checks
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        if self.n_arcs < 1 or not self.check_step > 0:
            raise ConfigError(
                f"LibraryConfig: need n_arcs >= 1 and check_step > 0, got {self.n_arcs}, "
                f"{self.check_step}"
            )


class LibraryPeer(_Peer):
    """Constant-curvature arcs; those passing within robot radius of lidar obstacles are pruned.

    The K outputs are farthest-point spread among the free arcs, starting from the one closest
    to straight ahead; when fewer than K are free the rest are the least-blocked ones (longest
    free prefix).
    """

    name = "library"
    config_class = LibraryConfig

    def __init__(self, task: TaskSpec, sensor: SensorSpec, cfg: LibraryConfig | None = None):
        self.task, self.sensor = task, sensor
        self.cfg = cfg or LibraryConfig()
        c, d = self.cfg, task.horizon
        half = task.half_fov
        self.bearings = np.linspace(-half, half, c.n_arcs) if c.n_arcs > 1 else np.zeros(1)
        s_wp = _waypoint_arclengths(d, task.n_waypoints)
        self.arcs = arc_fan(self.bearings, d, s_wp)  # (N, T, 2)
        self._s = np.arange(c.check_step / 2, d, c.check_step)  # (S,) check points
        self._dense = arc_fan(self.bearings, d, self._s)  # (N, S, 2)

    def free_length(self, obs: Observation) -> np.ndarray:
        """(n_arcs,) arc length [m] before each arc first comes within robot radius of an
        obstacle; ``horizon`` for a free arc. Points off the grid count as free."""
        c = self.cfg
        points = scan_points(obs, self.sensor, c.perception)
        og = build_obstacle_grid(points, c.perception, self.sensor.mount_height)
        clearance = obstacle_clearance(og.obstacle, c.perception.grid.resolution).ravel()
        flat, inside = cell_index(self._dense, c.perception.grid)
        blocked = inside & (clearance[flat] < self.task.robot_radius)  # (N, S)
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(self._s))
        return np.append(self._s - c.check_step / 2, self.task.horizon)[first]

    def generate(self, obs: Observation) -> Generated:
        obs.validate(self.sensor.n_scans, self.sensor.n_velocities)  # dead lidar: not "all free"
        c, t = self.cfg, self.task
        free = self.free_length(obs)
        ok = np.flatnonzero(free >= t.horizon)
        picked = np.zeros(0, np.int64)
        if len(ok):
            first = int(np.argmin(np.abs(self.bearings[ok])))
            picked = ok[farthest_point_order(self.arcs[ok], min(t.k, len(ok)), first)]
        rest = np.argsort(-free, kind="stable")
        rest = rest[~np.isin(rest, picked)]
        order = np.concatenate([picked, rest])[np.arange(t.k) % c.n_arcs]
        return Generated(self.arcs[order], free[order] / t.horizon)


# ---------------------------------------------------------------------------- straight, random


@dataclass
class StraightConfig:
    """K identical straight lines ahead (a sanity row: diversity 0, coverage of one direction);
    nothing to set beyond the task."""


class StraightPeer(_Peer):
    """K copies of the straight line ahead over the task's horizon, whatever the observation."""

    name = "straight"
    config_class = StraightConfig

    def __init__(self, task: TaskSpec, sensor: SensorSpec, cfg: StraightConfig | None = None):
        self.task, self.sensor = task, sensor
        self.cfg = cfg or StraightConfig()
        s = _waypoint_arclengths(task.horizon, task.n_waypoints)
        line = np.stack([s, np.zeros_like(s)], axis=-1)
        self._out = np.repeat(line[None], task.k, axis=0)

    def generate(self, obs: Observation) -> Generated:
        return Generated(self._out.copy())


@dataclass
class RandomConfig:
    """K random smooth curves within the task's field of view (ignores the observation)."""

    seed: int = 0

    def __post_init__(self) -> None:
        whole = isinstance(self.seed, int | np.integer) and not isinstance(self.seed, bool)
        if not whole or self.seed < 0:
            raise ConfigError(f"RandomConfig.seed must be an integer >= 0, got {self.seed!r}")


class RandomPeer(_Peer):
    """Cubic Bezier curves leaving the robot straight ahead and ending at a uniformly random
    bearing (within the task's field of view) at the task's horizon [m], waypoints spread evenly
    along the curve; the random stream is seeded once, so a run over the same frames in the
    same order is reproducible."""

    name = "random"
    config_class = RandomConfig

    def __init__(self, task: TaskSpec, sensor: SensorSpec, cfg: RandomConfig | None = None):
        self.task, self.sensor = task, sensor
        self.cfg = cfg or RandomConfig()
        self.rng = np.random.default_rng(self.cfg.seed)

    def reset(self) -> None:
        """Restart the random stream (a fresh peer's)."""
        self.rng = np.random.default_rng(self.cfg.seed)

    def generate(self, obs: Observation) -> Generated:
        t = self.task
        k, d, half = t.k, t.horizon, t.half_fov
        r = self.rng
        end_bearing = r.uniform(-half, half, k)
        end_heading = end_bearing + r.uniform(-0.5, 0.5, k) * half
        p3 = d * np.stack([np.cos(end_bearing), np.sin(end_bearing)], axis=-1)
        p1 = np.stack([r.uniform(0.2, 0.5, k) * d, np.zeros(k)], axis=-1)
        back = r.uniform(0.2, 0.5, k)[:, None] * d
        p2 = p3 - back * np.stack([np.cos(end_heading), np.sin(end_heading)], axis=-1)
        u = np.linspace(0.0, 1.0, 200)[None, :, None]
        curve = 3 * (1 - u) ** 2 * u * p1[:, None] + 3 * (1 - u) * u**2 * p2[:, None]
        curve = curve + u**3 * p3[:, None]  # (K, 200, 2), P0 = origin
        out = np.stack([resample_polyline(cv, np.inf, t.n_waypoints) for cv in curve])
        return Generated(out)


# ---------------------------------------------------------------------------- oracle


@dataclass
class OracleConfig:
    """The frame's ground truth; ``k`` None keeps all G paths, else repeat/truncate to k."""

    k: int | None = None

    def __post_init__(self) -> None:
        if self.k is not None and self.k < 1:
            raise ConfigError(f"OracleConfig.k must be >= 1 or None, got {self.k}")


class OracleGenerator(_Peer):
    """Returns the ground-truth paths of the frame (the table's reference row).

    With ``k`` set, the G paths are repeated cyclically or truncated to k (truncation lowers
    coverage). A frame without ground truth yields k (or 1) stand-still paths at the robot.
    """

    name = "oracle"
    config_class = OracleConfig

    def __init__(
        self,
        task: TaskSpec | None = None,
        sensor: SensorSpec | None = None,
        cfg: OracleConfig | None = None,
    ) -> None:
        self.task, self.sensor = task, sensor  # the frame's ground truth needs neither
        self.cfg = cfg or OracleConfig()

    def generate_frame(self, frame: EvalFrame) -> Generated:
        gt = np.asarray(frame.gt_paths, dtype=np.float32)
        k = self.cfg.k or max(len(gt), 1)
        if len(gt) == 0:
            return Generated(np.zeros((k, gt.shape[1], 2), np.float32))
        return Generated(gt[np.arange(k) % len(gt)])
