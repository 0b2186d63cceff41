"""Paths checked against what the lidar sees.

An obstacle is a return standing more than ``obstacle_height`` above the local ground (the
obstacle grid of ``generators.perception``: the lowest return within ``ground_window``) and
less than ``max_height`` above it (higher ones are canopy, ceilings, overhangs the robot passes
under). All scans of the observation count, older ones ego-motion compensated; returns within
``ignore_within`` of the sensor are taken for the robot itself (a real VLP-16 recording had 44%
of its returns within 1 m) and ignored, so are isolated returns (fewer than ``min_points``
obstacle returns in their grid cell: dust, rain, noise).

A path's *clear length* is how far along it, from the robot through its waypoints, the robot's
disc (radius from the task spec) stays off every obstacle; a path is *blocked* when that is
shorter than the path. "Clear" means no *visible* obstacle: ground the lidar does not see
(behind a wall, beyond the last ring) is not checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.generators.perception import PerceptionConfig, past_poses
from mtgnav.sensors.scan import Observation
from mtgnav.spec import LidarGeometry, SensorSpec, TaskSpec
from mtgnav.world.localgrid import LocalGridConfig


def _kernels():
    """The compiled kernels (``planning._kernels``), imported on first use: numba loads with
    the first check, not when this module is imported."""
    from mtgnav.planning import _kernels

    return _kernels


@dataclass(frozen=True)
class SafetyConfig:
    """What counts as a visible obstacle and how finely paths are checked (lengths [m])."""

    obstacle_height: float = 0.25  # above the local ground: taller returns are obstacles ...
    max_height: float = 1.8  # ... up to this height
    ignore_within: float = 1.0  # returns this close to the sensor are the robot itself
    ground_window: float = 1.0  # local ground = lowest return within this window
    resolution: float = 0.2  # ground and noise grid cell
    x_range: tuple[float, float] = (-10.0, 30.0)  # checked region, robot frame
    y_range: tuple[float, float] = (-30.0, 30.0)
    min_points: int = 2  # obstacle returns a grid cell needs for them to count
    step: float = 0.05  # path sampling step

    def __post_init__(self) -> None:
        for name in ("obstacle_height", "ground_window", "resolution", "step"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"SafetyConfig.{name} must be finite and > 0, got {value!r}")
        if not self.max_height > self.obstacle_height:
            raise ConfigError(
                f"SafetyConfig.max_height ({self.max_height}) must exceed obstacle_height "
                f"({self.obstacle_height})"
            )
        if not self.ignore_within >= 0:
            raise ConfigError(f"SafetyConfig.ignore_within must be >= 0, got {self.ignore_within}")
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if not lo < 0 < hi:
                raise ConfigError(f"SafetyConfig.{name} must contain 0, got {(lo, hi)}")
        if isinstance(self.min_points, bool) or not isinstance(self.min_points, int):
            raise ConfigError(f"SafetyConfig.min_points must be an integer, got {self.min_points}")
        if self.min_points < 1:
            raise ConfigError(f"SafetyConfig.min_points must be >= 1, got {self.min_points}")

    def perception(self) -> PerceptionConfig:
        """The obstacle-grid settings these stand for."""
        grid = LocalGridConfig(
            x_range=self.x_range, y_range=self.y_range, resolution=self.resolution
        )
        return PerceptionConfig(
            grid=grid,
            min_range=self.ignore_within,
            ground_window=self.ground_window,
            step_height=self.obstacle_height,
            max_height=self.max_height,
        )


class SafetyCheck:
    """The safety check of one sensor and ``SafetyConfig``, compiled (``planning._kernels``), with
    buffers allocated once and reused by every call: what a planner runs each cycle.

    ``obstacles(obs)`` finds the visible obstacles of an observation (module docstring);
    ``clearance(trajs, radius)`` checks paths against the last ones found, bucketed on the
    obstacle grid (``resolution`` cells): each path sample is tested against the obstacle
    points of the cells its disc's bounding box touches, one cell more on each side, exactly
    as a nearest-neighbour search would (the distance itself, no rounding to cells).
    """

    def __init__(self, sensor: SensorSpec, cfg: SafetyConfig | None = None) -> None:
        self.sensor = sensor
        self.cfg = cfg or SafetyConfig()
        self._pcfg = self.cfg.perception()
        grid = self._pcfg.grid
        h, w = grid.shape
        self._grid = np.array([grid.x_range[0], grid.y_range[0], grid.resolution, h, w], float)
        window = max(1, int(round(self._pcfg.ground_window / grid.resolution))) | 1
        p = self._pcfg
        self._params = np.array(
            [p.min_range, p.ground_radius, p.ground_percentile, sensor.mount_height,
             p.max_height, self.cfg.obstacle_height, self.cfg.min_points, window],
            float,
        )  # fmt: skip
        self._zmin = np.full(h * w, np.inf)
        self._row_min = np.full(h * w, np.inf)
        self._counts = np.zeros(h * w, np.int64)
        self._hist = np.zeros(4096, np.int64)
        self._buckets = _Buckets()
        self._geometry: LidarGeometry | None = None
        self._size = -1
        self._n = 0

    def _fit(self, obs: Observation) -> None:
        g = obs.geometry
        if self._geometry is None or not (
            np.array_equal(g.elevations, self._geometry.elevations)
            and np.array_equal(g.azimuths, self._geometry.azimuths)
        ):
            self._geometry = g
            self._dirs = np.ascontiguousarray(g.directions().reshape(-1, 3).T)  # (3, R W)
        size = obs.ranges.size
        if size > self._size:
            self._size = size
            self._pts = np.empty((size, 3))
            self._zbuf = np.empty(size)
            self._flat = np.empty(size, np.int64)
            self._out = np.empty((size, 2))

    def obstacles(self, obs: Observation) -> np.ndarray:
        """Robot-frame positions (M, 2) [m] of the obstacle returns of ``obs``: a view of a
        buffer, overwritten by the next call."""
        self._fit(obs)
        n_scans = obs.ranges.shape[0]
        times = -(n_scans - 1 - np.arange(n_scans)) * self.sensor.scan_period
        poses = past_poses(
            obs.velocities, times, self.sensor.velocity_period, self._pcfg.integration_step
        )
        frames = np.column_stack(
            [poses[:, 0], poses[:, 1], np.cos(poses[:, 2]), np.sin(poses[:, 2])]
        )
        ranges = obs.ranges.reshape(n_scans, -1)
        self._n = _kernels().visible_obstacles(
            ranges, self._dirs, frames, self._params, self._grid, self._pts, self._zbuf,
            self._flat, self._zmin, self._row_min, self._counts, self._hist, self._out,
        )  # fmt: skip
        return self._out[: self._n]

    def clearance(
        self, trajs: np.ndarray, radius: float, step: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """clear_length (K,) and path_length (K,) [m] of paths (K, T, 2) against the obstacles
        of the last ``obstacles`` call (``path_clearance``'s)."""
        step = self.cfg.step if step is None else step
        obstacles = self._out[: self._n]
        clear, total, _ = _clearance(trajs, obstacles, radius, step, True, self._buckets)
        return clear, total


def visible_obstacles(
    obs: Observation, sensor: SensorSpec, cfg: SafetyConfig | None = None
) -> np.ndarray:
    """Robot-frame positions (M, 2) [m] of the obstacle returns of ``obs``; see the module
    docstring for what counts."""
    return SafetyCheck(sensor, cfg).obstacles(obs).copy()


def _samples(trajs: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples along polylines from the origin through waypoints (K, T, 2): centres of equal
    pieces (at most ``step`` long) of every segment. Returns points (K, M, 2), piece lengths
    (K, M) and the arc length at each piece's start (K, M) [m]."""
    p = np.concatenate([np.zeros_like(trajs[:, :1]), trajs], axis=1).astype(np.float64)
    seg = np.diff(p, axis=1)  # (K, T, 2)
    length = np.hypot(seg[..., 0], seg[..., 1])  # (K, T)
    n = int(np.clip(np.ceil(length.max(initial=0.0) / step), 1, 4096))
    t = (np.arange(n) + 0.5) / n
    pts = p[:, :-1, None, :] + t[:, None] * seg[:, :, None, :]  # (K, T, n, 2)
    w = np.broadcast_to(length[..., None] / n, pts.shape[:-1]).reshape(len(p), -1)
    start = np.cumsum(w, axis=1) - w
    return pts.reshape(len(p), -1, 2), w, start


class _Buckets:
    """Obstacle points sorted by the cells of a grid around the paths (``_kernels.bucket``),
    in buffers that grow on demand and are reused."""

    def __init__(self) -> None:
        self.start = np.zeros(0, np.int64)
        self.order = np.zeros(0, np.int64)

    def fill(self, obstacles: np.ndarray, trajs: np.ndarray, radius: float) -> np.ndarray:
        """Bucket ``obstacles`` (M, 2) on a grid over the box of the paths (K, T, 2) and the
        origin grown by ``radius`` (cells at least a radius wide, at most ~1024 x 1024 of
        them): obstacles off it are farther than the radius from every path sample. Returns
        the grid (x0, y0, cell side, H, W)."""
        ends = trajs.reshape(-1, 2)
        ends = ends[np.isfinite(ends).all(axis=1)]
        pad = 1.001 * radius + 1e-6  # a hair more than the radius: no rounding drops one
        lo = np.minimum(ends.min(axis=0, initial=0.0), 0.0) - pad
        hi = np.maximum(ends.max(axis=0, initial=0.0), 0.0) + pad
        side = max(radius, float((hi - lo).max()) / 1024)
        h, w = (np.floor((hi - lo) / side).astype(np.int64) + 1).tolist()
        if h * w + 1 > len(self.start):
            self.start = np.empty(h * w + 1, np.int64)
        if len(obstacles) > len(self.order):
            self.order = np.empty(max(len(obstacles), 2 * len(self.order)), np.int64)
        grid = np.array([lo[0], lo[1], side, h, w], float)
        _kernels().bucket(obstacles, len(obstacles), grid, self.start, self.order)
        return grid


def _clearance(
    trajs: np.ndarray,
    obstacles: np.ndarray,
    radius: float,
    step: float,
    first_only: bool,
    buckets: _Buckets,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``path_clearance`` of paths (K, T, 2) against obstacles (M, 2) float64 (C order), with
    ``buckets`` for its buffers; the collision share is 0 with ``first_only`` (only each
    path's first hit is looked for)."""
    trajs = np.asarray(trajs, dtype=np.float64)
    pts, w, start = _samples(trajs, step)
    total = w.sum(axis=1)
    if len(obstacles) == 0 or not radius > 0:  # no sample can be closer than radius to one
        return total.copy(), total, np.zeros(len(trajs))
    grid = buckets.fill(obstacles, trajs, float(radius))
    hit = np.empty(w.shape, bool)
    _kernels().hits(
        pts, obstacles, grid, buckets.start, buckets.order, float(radius), first_only, hit
    )
    any_hit = hit.any(axis=1)
    first = np.argmax(hit, axis=1)
    clear = np.where(any_hit, start[np.arange(len(trajs)), first], total)
    if first_only:
        return clear, total, np.zeros(len(trajs))
    share = np.divide((w * hit).sum(axis=1), total, out=np.zeros(len(trajs)), where=total > 0)
    return clear, total, share


def path_clearance(
    trajs: np.ndarray, obstacles: np.ndarray, radius: float, step: float = 0.05
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How far each path stays clear of point obstacles.

    Args:
        trajs: (K, T, 2) waypoints [m], robot frame, origin excluded (the path starts at 0, 0).
        obstacles: (M, 2) obstacle positions [m].
        radius: the robot's radius [m]: a sample closer than this to an obstacle collides.
        step: sampling step along the paths [m].

    Returns:
        clear_length (K,) [m]: arc length up to the first colliding piece (the path length when
            none collides); at most ``step`` short of the exact contact point.
        path_length (K,) [m].
        collision_share (K,): share of the path's length that collides.
    """
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 2)
    return _clearance(trajs, obstacles, radius, step, False, _Buckets())


def truncate_paths(trajs: np.ndarray, clear_length: np.ndarray) -> np.ndarray:
    """Paths (K, T, 2) cut at their clear length (K,) [m]: waypoints beyond it move back onto
    the point at that arc length from the robot, so the shape stays (K, T, 2)."""
    trajs = np.asarray(trajs, dtype=np.float64)
    c = np.asarray(clear_length, dtype=np.float64)[:, None]  # (K, 1)
    p = np.concatenate([np.zeros_like(trajs[:, :1]), trajs], axis=1)  # (K, T + 1, 2)
    seg = np.hypot(*np.diff(p, axis=1).transpose(2, 0, 1))  # (K, T)
    cum = np.concatenate([np.zeros_like(c), np.cumsum(seg, axis=1)], axis=1)  # (K, T + 1)
    i = np.clip((cum[:, 1:] < c).sum(axis=1), 0, seg.shape[1] - 1)[:, None]  # segment of c
    rows = np.arange(len(p))[:, None]
    frac = np.divide(c - cum[rows, i], seg[rows, i], out=np.zeros_like(c), where=seg[rows, i] > 0)
    stop = p[rows, i] + np.clip(frac, 0, 1)[..., None] * (p[rows, i + 1] - p[rows, i])  # (K,1,2)
    return np.where((cum[:, 1:] > c)[..., None], stop, trajs).astype(np.float32)


def collision_share(
    trajs: np.ndarray, obstacles: np.ndarray, radius: float, step: float = 0.05
) -> float:
    """Share of the length of paths (K, T, 2) [m] that runs within ``radius`` of obstacles
    (M, 2), pooled over the K paths (longer paths weigh more); 0 for paths of no length."""
    _, total, share = path_clearance(trajs, obstacles, radius, step)
    length = total.sum()
    return float((share * total).sum() / length) if length > 0 else 0.0


def obstacle_share(
    trajs: np.ndarray,
    obs: Observation,
    sensor: SensorSpec,
    task: TaskSpec,
    cfg: SafetyConfig | None = None,
) -> float:
    """Share of the generated paths' length (K, T, 2) [m] that runs within the robot's radius of
    an obstacle visible in ``obs``: the Table I column "through visible obstacles"."""
    cfg = cfg or SafetyConfig()
    obstacles = visible_obstacles(obs, sensor, cfg)
    return collision_share(trajs, obstacles, task.robot_radius, cfg.step)
