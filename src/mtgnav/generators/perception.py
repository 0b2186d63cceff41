"""Lidar-only perception of the classical peers: motion-compensated points and an obstacle grid.

Only the observation is used (the scans and the odometry), never the map: the peers see
geometry, not semantics. The grid is robot-centred and heading-aligned (``LocalGridConfig``
conventions: row i is forward distance x, column j is lateral offset y, y to the left).
Heights are in the sensor frame, so the ground under the robot lies at about -mount height
(``SensorSpec.mount_height``); the scan and odometry periods are the ``SensorSpec``'s too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec
from mtgnav.world.localgrid import LocalGridConfig


def _ndimage():
    """``scipy.ndimage``, imported on first use: a process that only plans never loads it
    (tens of MB of resident memory)."""
    from scipy import ndimage

    return ndimage


def _peer_grid() -> LocalGridConfig:
    return LocalGridConfig(x_range=(-5.0, 25.0), y_range=(-20.0, 20.0), resolution=0.2)


@dataclass(frozen=True)
class PerceptionConfig:
    """How scans become an obstacle grid (lengths [m], times [s])."""

    grid: LocalGridConfig = field(default_factory=_peer_grid)
    integration_step: float = 0.005  # step of the backward unicycle integration
    min_range: float = 0.5  # closer returns are the robot itself
    ground_radius: float = 6.0  # points this close to the robot estimate the global ground
    ground_percentile: float = 10.0  # robust low percentile of their heights
    ground_window: float = 1.0  # local ground = lowest return within this window
    step_height: float = 0.2  # points higher above the local ground are obstacles ...
    max_height: float = 2.0  # ... up to this height; higher ones are canopy and overhangs
    max_slope: float = 0.4  # rise over run of the local ground beyond which a cell is steep
    min_points: int = 1  # obstacle returns a cell needs to count as an obstacle

    def __post_init__(self) -> None:
        positive = ("integration_step", "ground_radius")
        positive += ("ground_window", "step_height", "max_slope")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"PerceptionConfig.{name} must be > 0, got {getattr(self, name)}")
        if not self.max_height > self.step_height:
            raise ConfigError(
                f"PerceptionConfig.max_height ({self.max_height}) must exceed step_height "
                f"({self.step_height})"
            )
        if not 0 <= self.ground_percentile <= 100:
            raise ConfigError("PerceptionConfig.ground_percentile must lie in [0, 100]")
        if self.min_range < 0 or self.min_points < 1:
            raise ConfigError("PerceptionConfig: min_range must be >= 0 and min_points >= 1")


def past_poses(
    velocities: np.ndarray, times: np.ndarray, velocity_period: float, step: float
) -> np.ndarray:
    """Robot poses (N, 3) = (x, y, yaw) at past ``times`` (N,) [s, <= 0] in the current frame.

    Integrates the unicycle dx/dt = v cos(yaw), dy/dt = v sin(yaw), dyaw/dt = w backward from
    the current pose (0, 0, 0). velocities (V, 2) = (v [m/s], w [rad/s]), oldest first, each held
    over the ``velocity_period`` that ends at its stamp (the newest one ends now); times before
    the oldest reading reuse it.
    """
    vel = np.asarray(velocities, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    horizon = max(0.0, -float(times.min(initial=0.0)))
    n = max(1, int(np.ceil(horizon / step)))
    h = horizon / n
    mid = (np.arange(n) + 0.5) * h  # (n,) seconds before now, substep centres
    idx = np.clip(len(vel) - 1 - np.floor(mid / velocity_period).astype(np.int64), 0, len(vel) - 1)
    v, w = vel[idx, 0], vel[idx, 1]
    yaw = -np.concatenate([[0.0], np.cumsum(w * h)])  # (n + 1,) heading at -j h
    yaw_mid = yaw[:-1] - 0.5 * w * h
    x = -np.concatenate([[0.0], np.cumsum(v * np.cos(yaw_mid) * h)])
    y = -np.concatenate([[0.0], np.cumsum(v * np.sin(yaw_mid) * h)])
    back = np.arange(n + 1) * h
    return np.stack([np.interp(-times, back, c) for c in (x, y, yaw)], axis=-1)


def scan_points(obs: Observation, sensor: SensorSpec, cfg: PerceptionConfig) -> np.ndarray:
    """Returns (N, 3) x, y, z [m] of all scans of ``obs`` in the current sensor frame.

    Older scans are ego-motion compensated: scan s (oldest first) was taken
    (S - 1 - s) * ``sensor.scan_period`` ago, from the pose that ``past_poses`` integrates from
    the odometry (one reading per ``sensor.velocity_period``); pitch and roll are ignored.
    """
    n_scans = obs.ranges.shape[0]
    dirs = obs.geometry.directions().reshape(-1, 3).T  # (3, R W) unit x, y, z per beam
    times = -(n_scans - 1 - np.arange(n_scans)) * sensor.scan_period
    poses = past_poses(obs.velocities, times, sensor.velocity_period, cfg.integration_step)
    ranges = obs.ranges.reshape(n_scans, -1)  # (S, R W)
    beams = [np.flatnonzero(r > cfg.min_range) for r in ranges]  # returns of each scan
    out = np.empty((sum(len(b) for b in beams), 3))
    start = 0
    for s, beam in enumerate(beams):
        r = ranges[s, beam]
        # One (n,) array per coordinate: masking (R, W, 3) arrays costs several times more.
        x, y, z = (d[beam] * r for d in dirs)
        rows = slice(start, start + len(beam))
        # A past robot frame relates to the current one as a robot frame to the map frame
        # (``to_map_frame``, written out per coordinate).
        px, py, yaw = poses[s]
        c, sn = np.cos(yaw), np.sin(yaw)
        out[rows, 0] = px + c * x - sn * y
        out[rows, 1] = py + sn * x + c * y
        out[rows, 2] = z
        start += len(beam)
    return out


def cell_index(xy: np.ndarray, grid: LocalGridConfig) -> tuple[np.ndarray, np.ndarray]:
    """Flat cell index (...) of robot-frame points (..., 2) and whether they lie on the grid
    (``GridFrame.world_to_cell`` and ``contains``, on rows and columns apart: no (..., 2)
    temporaries)."""
    rows, cols = grid.frame.row_col(np.asarray(xy, dtype=np.float64))
    r, c = np.floor(rows).astype(np.int64), np.floor(cols).astype(np.int64)
    h, w = grid.shape
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    return np.where(inside, r * w + c, 0), inside


@dataclass
class ObstacleGrid:
    """What the lidar tells about each local-grid cell; all (H, W).

    Attributes:
        ground: float local ground height [m, sensor frame].
        obstacle: bool, returns stand step_height..max_height above the local ground.
        steep: bool, the local ground rises faster than max_slope.
        observed: bool, the cell has any return (the rest is unknown).
    """

    ground: np.ndarray
    obstacle: np.ndarray
    steep: np.ndarray
    observed: np.ndarray
    grid: LocalGridConfig


@dataclass
class LocalGround:
    """The local ground a set of sensor-frame points (N, 3) shows, and where those points lie.

    Attributes:
        ground: (H, W) float local ground height [m, sensor frame].
        supported: (H, W) bool, a kept return lies within ``ground_window`` (else ``ground`` is
            the global ground).
        flat: (N,) int64 flat cell index of each point (0 off the grid).
        inside: (N,) bool, the point lies on the grid.
        keep: (N,) bool, inside and below the canopy cut: the returns the ground comes from.
    """

    ground: np.ndarray
    supported: np.ndarray
    flat: np.ndarray
    inside: np.ndarray
    keep: np.ndarray


def local_ground(points: np.ndarray, cfg: PerceptionConfig, mount_height: float) -> LocalGround:
    """The local ground of ``build_obstacle_grid`` (which see) under sensor-frame points (N, 3)
    of a lidar ``mount_height`` [m] above the ground under the robot."""
    grid = cfg.grid
    h, w = grid.shape
    pts = np.asarray(points, dtype=np.float64)
    flat, inside = cell_index(pts[:, :2], grid)
    # Within ground_radius: hypot(x, y) >= max(|x|, |y|), so only points in the square around
    # the robot need their hypot (the same points, far fewer hypots).
    x, y, radius = pts[:, 0], pts[:, 1], cfg.ground_radius
    square = np.flatnonzero((np.abs(x) < radius) & (np.abs(y) < radius))
    near = square[np.hypot(x[square], y[square]) < radius]
    z_all = pts[near, 2] if len(near) else pts[:, 2]
    g0 = float(np.percentile(z_all, cfg.ground_percentile)) if len(z_all) else -mount_height
    keep = inside & (pts[:, 2] < g0 + cfg.max_height)

    zmin = np.full(h * w, np.inf)
    np.minimum.at(zmin, flat[keep], pts[keep, 2])
    win = max(1, int(round(cfg.ground_window / grid.resolution))) | 1
    low = _ndimage().minimum_filter(zmin.reshape(h, w), size=win, mode="constant", cval=np.inf)
    supported = np.isfinite(low)
    return LocalGround(np.where(supported, low, g0), supported, flat, inside, keep)


def build_obstacle_grid(
    points: np.ndarray, cfg: PerceptionConfig, mount_height: float
) -> ObstacleGrid:
    """Obstacle grid from sensor-frame points (N, 3) of a lidar ``mount_height`` [m] above the
    ground under the robot.

    The global ground is a low percentile of the heights near the robot (-mount_height when
    there are no returns at all; the heights of all returns when none is near); returns more than
    max_height above it (canopy) are dropped. The local ground of a cell is the lowest return
    within ``ground_window`` (the global ground where the window has none); a cell is an
    obstacle when at least ``min_points`` returns stand step_height..max_height above its local
    ground, and steep where that ground's gradient exceeds ``max_slope`` (only where the
    gradient is supported by returns all around).
    """
    grid = cfg.grid
    h, w = grid.shape
    pts = np.asarray(points, dtype=np.float64)
    lg = local_ground(pts, cfg, mount_height)
    ground, supported = lg.ground, lg.supported
    flat, z = lg.flat[lg.keep], pts[lg.keep, 2]

    dz = z - ground.ravel()[flat]
    tall = (dz > cfg.step_height) & (dz < cfg.max_height)
    obstacle = np.bincount(flat[tall], minlength=h * w).reshape(h, w) >= cfg.min_points
    gx, gy = np.gradient(ground, grid.resolution)  # rows are x, columns y
    steep = (np.hypot(gx, gy) > cfg.max_slope) & _ndimage().binary_erosion(
        supported, np.ones((3, 3), bool), border_value=0
    )
    observed = np.bincount(flat, minlength=h * w).reshape(h, w) > 0
    return ObstacleGrid(ground, obstacle, steep, observed, grid)


def obstacle_clearance(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """(H, W) distance [m] from each cell centre to the nearest blocked cell (inf if none)."""
    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    return _ndimage().distance_transform_edt(~blocked) * resolution
