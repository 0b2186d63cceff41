"""Lidar odometry: the robot's velocities estimated from its own clouds (scan-to-scan ICP).

For a recording without an odometry topic (``--odom-source lidar``): each cloud is registered
onto the one before it with planar point-to-line ICP (x, y, yaw; nearest neighbours from a
``scipy.spatial.cKDTree``), over the vertical structure the clouds see (walls, trunks, poles)
on a grid. The motion between two clouds, divided by the time between their stamps, is one
velocity reading (v forward [m/s], w [rad/s]) stamped at the middle of the two. A pair that does
not register (too few points, no convergence, a jump no robot makes) gives no reading: a gap,
which the consumers treat as missing odometry. The lidar is taken to sit above the robot's base
origin, axes aligned (as ``data.from_bag`` assumes), so its planar motion is the base's.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from mtgnav.config import ConfigError
from mtgnav.sensors.pointcloud import PointCloudError, as_points


@dataclass
class LidarOdometryConfig:
    """How clouds are registered (lengths [m], speeds [m/s], turn rates [rad/s])."""

    min_height: float = 0.3  # above the ground (mount height below the lidar): points used
    max_height: float = 3.0  # below this above the ground (no overhanging canopy)
    max_range: float = 40.0  # horizontal range of the points used
    voxel: float = 0.25  # one point per grid cell of this size ...
    min_span: float = 0.2  # ... whose returns span this much in height (a vertical surface)
    max_distance: float = 1.0  # correspondences first farther apart are dropped ...
    min_distance: float = 0.2  # ... and this far at the last iterations
    iterations: int = 30
    min_points: int = 30  # fewer matched points: no reading
    max_speed: float = 5.0  # faster than this: a failed registration, no reading
    max_turn_rate: float = 3.0

    def __post_init__(self) -> None:
        for name in ("min_height", "max_height", "max_range", "voxel", "min_span", "max_distance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"LidarOdometryConfig.{name} must be > 0, got {v!r}")
        if not 0 < self.min_distance <= self.max_distance:
            raise ConfigError("LidarOdometryConfig needs 0 < min_distance <= max_distance")
        if self.min_height >= self.max_height:
            raise ConfigError("LidarOdometryConfig needs min_height < max_height")
        if self.iterations < 1 or self.min_points < 3:
            raise ConfigError("LidarOdometryConfig needs iterations >= 1 and min_points >= 3")


def planar_points(cloud: Any, mount_height: float, cfg: LidarOdometryConfig) -> np.ndarray:
    """The (P, 2) x, y of a cloud's vertical structure (as ``pointcloud.as_points`` takes the
    cloud; lidar frame [m]): one point (the mean) per ``voxel`` cell whose returns span at
    least ``min_span`` in height, above the ground band and within range.

    Only vertical surfaces (walls, trunks, poles) stay where they are when the lidar moves: the
    returns of a horizontal one (the ground, a slope, a canopy's underside) lie on circles about
    the sensor and move with it, which would pull the estimate towards standing still."""
    xyz = as_points(cloud).xyz
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    height = xyz[:, 2] + mount_height
    rng = np.hypot(xyz[:, 0], xyz[:, 1])
    keep = (height > cfg.min_height) & (height < cfg.max_height) & (rng < cfg.max_range)
    xyz = xyz[keep]
    if len(xyz) == 0:
        return np.zeros((0, 2))
    cells = np.floor(xyz[:, :2] / cfg.voxel).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    n = len(counts)
    zmin = np.full(n, np.inf)
    zmax = np.full(n, -np.inf)
    np.minimum.at(zmin, inverse, xyz[:, 2])
    np.maximum.at(zmax, inverse, xyz[:, 2])
    mean = np.stack([np.bincount(inverse, xyz[:, k], n) for k in (0, 1)], axis=1)
    mean /= counts[:, None]
    return mean[zmax - zmin >= cfg.min_span]


def line_normals(points: np.ndarray, tree: cKDTree, k: int = 6) -> np.ndarray:
    """Unit normals (Q, 2) of the local line through each point of ``points`` (Q, 2) and its
    ``k - 1`` nearest neighbours (the smallest principal axis); NaN where it is no line."""
    k = min(k, len(points))
    _, idx = tree.query(points, k=k)
    nb = points[idx] - points[idx].mean(axis=1, keepdims=True)  # (Q, k, 2)
    cov = np.einsum("qki,qkj->qij", nb, nb)  # (Q, 2, 2)
    vals, vecs = np.linalg.eigh(cov)  # ascending eigenvalues
    normals = vecs[:, :, 0]
    flat = vals[:, 0] > 0.1 * vals[:, 1]  # a blob, not a line: no reliable direction
    normals[flat] = np.nan
    return normals


def register(
    new: np.ndarray,
    old_tree: cKDTree,
    old: np.ndarray,
    old_normals: np.ndarray,
    guess: np.ndarray,
    cfg: LidarOdometryConfig,
) -> np.ndarray | None:
    """Pose (dx, dy, dyaw) of the newer cloud's frame in the older one's, from planar points
    ``new`` (P, 2) and ``old`` (Q, 2) (``old_tree`` its tree, ``old_normals`` (Q, 2) its line
    normals), starting at ``guess`` (3,); None when fewer than ``min_points`` points match.

    Point-to-line ICP: each moved point's distance to the line through its nearest old point
    is minimised (Gauss-Newton, small-angle steps), so that points may slide along a wall, as
    the beams' footprints do when the lidar moves; point-to-point matching would pin them and
    underestimate the motion."""
    x, y, yaw = (float(v) for v in guess)
    for it in range(cfg.iterations):
        c, s = math.cos(yaw), math.sin(yaw)
        moved = new @ np.array([[c, s], [-s, c]]) + (x, y)
        frac = it / max(cfg.iterations - 1, 1)
        limit = cfg.max_distance + (cfg.min_distance - cfg.max_distance) * frac
        dist, idx = old_tree.query(moved, distance_upper_bound=limit)
        ok = np.isfinite(dist)
        ok[ok] = np.isfinite(old_normals[idx[ok], 0])
        if ok.sum() < cfg.min_points:
            return None
        p, q, n = moved[ok], old[idx[ok]], old_normals[idx[ok]]
        # residual n . (p + dtheta * perp(p - centre) + dt - q), about the moved points' centre
        centre = p.mean(axis=0)
        rel = p - centre
        a = np.column_stack([n[:, 0], n[:, 1], n[:, 1] * rel[:, 0] - n[:, 0] * rel[:, 1]])
        b = ((q - p) * n).sum(axis=1)
        step, *_ = np.linalg.lstsq(a, b, rcond=None)
        dtx, dty, dth = (float(v) for v in step)
        cd, sd = math.cos(dth), math.sin(dth)
        rot = np.array([[cd, -sd], [sd, cd]])
        # the update rotates by dth about ``centre`` and shifts by (dtx, dty)
        x, y = rot @ (np.array([x, y]) - centre) + centre + (dtx, dty)
        yaw += dth
        if abs(dth) < 1e-6 and math.hypot(dtx, dty) < 1e-5:
            break
    return np.array([x, y, yaw])


def lidar_velocities(
    clouds: Iterable[tuple[int, Any]],
    mount_height: float,
    cfg: LidarOdometryConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity readings from consecutive clouds ``(stamp [ns], points)`` (ascending stamps;
    points in the lidar frame [m], as ``pointcloud.as_points`` takes them), read one at a time:
    stamps (R,) int64 [ns] (the middle of each registered pair) and (R, 2) (v [m/s],
    w [rad/s]), R <= N - 1 for N clouds."""
    cfg = cfg or LidarOdometryConfig()
    out_t: list[int] = []
    out_v: list[tuple[float, float]] = []
    prev = None
    guess = np.zeros(3)
    for stamp, cloud in clouds:
        try:
            pts = planar_points(cloud, mount_height, cfg)
        except PointCloudError:  # a malformed cloud: a gap in the readings
            pts = np.zeros((0, 2))
        pose = None
        if prev is not None and len(pts) >= cfg.min_points and stamp > prev[0]:
            prev_stamp, old, tree, normals = prev
            dt = (int(stamp) - int(prev_stamp)) * 1e-9
            pose = register(pts, tree, old, normals, guess, cfg)
            if pose is not None:
                dx, dy, dyaw = pose
                v = math.copysign(math.hypot(dx, dy), dx) / dt
                w = dyaw / dt
                if abs(v) <= cfg.max_speed and abs(w) <= cfg.max_turn_rate:
                    out_t.append((int(stamp) + int(prev_stamp)) // 2)
                    out_v.append((v, w))
                else:
                    pose = None
        guess = pose if pose is not None else np.zeros(3)  # constant velocity, else rest
        if len(pts) >= cfg.min_points:
            tree = cKDTree(pts)
            prev = (int(stamp), pts, tree, line_normals(pts, tree))
        else:
            prev = None
    return np.array(out_t, np.int64), np.array(out_v, np.float64).reshape(-1, 2)
