"""Ground-truth trajectories: the paper's grid-search paths to every traversable direction ahead.

Per frame, one single-source Dijkstra from the robot over a local crop of the inflated,
clearance-weighted costmap serves all targets. The ``TaskSpec`` decides the profile, robot
radius, field of view, horizon D and waypoint count T. Candidate targets are the reachable cells
at distance D (to D + ``target_band``) from the robot within the field of view; per angular bin
of ``target_spacing_deg`` the cell with the most clearance is kept (nearest to D on ties). Each
target's tree path is string-pulled (``planner.string_pull``), truncated to D of arc length and
resampled to T waypoints. Paths outside the view are then dropped (``view_mask``, the paper's
"traversable directions in the robot's 120 degree perception"): a target inside the field of
view can still be reached by a path that first turns around behind the robot, or whose first D
metres end outside the view after a detour. The remaining set is reduced to a small covering
set (greedy set cover) under the average Hausdorff distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mtgnav.config import ConfigError
from mtgnav.geometry import pairwise_hausdorff
from mtgnav.groundtruth.planner import (
    build_costmap,
    dijkstra,
    nearest_free,
    string_pull,
    trace_path,
)
from mtgnav.spec import TaskSpec
from mtgnav.world.grid import SemanticMap, to_robot_frame


@dataclass
class GroundTruthConfig:
    """Ground-truth search settings (lengths [m], angles [deg]); what is searched for (D, field
    of view, waypoints, profile, robot radius) is the ``TaskSpec``'s."""

    clearance_scale: float = 1.0  # c: clearance below which steps cost more
    clearance_weight: float = 2.0  # w: step cost multiplier 1 + w * max(0, (c - d) / c)
    planning_resolution: float = 0.2  # a multiple of the map resolution
    crop_size: float = 60.0  # side of the square search window around the robot
    target_spacing_deg: float = 2.0  # angular bin width of candidate targets
    target_band: float = 1.0  # targets lie at distance in [D, D + band]
    max_detour: float = 2.0  # keep targets whose path length <= max_detour * D
    merge_threshold: float = 1.5  # paths closer than this (average Hausdorff) merge
    start_radius: float = 1.0  # a blocked robot starts from the nearest free cell this close
    behind_slack: float = 0.3  # a waypoint may lie this far behind the robot (x >= -slack)
    end_slack_deg: float = 5.0  # a path's end may lie this far outside the field of view
    view_rule: bool = True  # drop paths outside the view (``view_mask``); False: keep all

    def __post_init__(self) -> None:
        positive = (
            "clearance_scale",
            "planning_resolution",
            "crop_size",
            "target_spacing_deg",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(
                    f"GroundTruthConfig.{name} must be > 0, got {getattr(self, name)}"
                )
        nonneg = (
            "clearance_weight",
            "target_band",
            "merge_threshold",
            "start_radius",
            "behind_slack",
            "end_slack_deg",
        )
        for name in nonneg:
            if not getattr(self, name) >= 0:
                raise ConfigError(
                    f"GroundTruthConfig.{name} must be >= 0, got {getattr(self, name)}"
                )
        if self.max_detour < 1:
            raise ConfigError(f"GroundTruthConfig.max_detour must be >= 1, got {self.max_detour}")

    def check_task(self, task: TaskSpec) -> None:
        """Raise ConfigError unless the search window covers ``task``'s targets."""
        need = 2 * (task.horizon + self.target_band)
        if self.crop_size < need:
            raise ConfigError(
                f"GroundTruthConfig.crop_size {self.crop_size} m must cover the targets: "
                f">= 2 * (task.horizon {task.horizon} + target_band {self.target_band}) = "
                f"{need} m"
            )


@dataclass
class GroundTruth:
    """Ground-truth trajectories of one frame, robot frame [m].

    Attributes:
        paths: (G, T, 2) float32 covering set of ``raw_paths`` (``reduce_paths``), ordered by
            target angle (right to left).
        raw_paths: (N, T, 2) float32 one path per target. Waypoint i lies at arc length
            (i + 1) * L / T from the robot; the origin itself is excluded.
        targets: (N, 2) float32 target positions, ordered by angle (right to left).
        selected: (G,) int64 index into ``raw_paths`` of each path in ``paths``.
        dropped: number of paths the view rule removed (not in ``raw_paths``).
        changed: True when the view rule changed the covering set (``paths``) of this frame.
    """

    paths: np.ndarray
    raw_paths: np.ndarray
    targets: np.ndarray
    selected: np.ndarray
    dropped: int = 0
    changed: bool = False

    @property
    def reachable(self) -> bool:
        """True when at least one target was reached (G > 0)."""
        return len(self.paths) > 0

    @staticmethod
    def empty(n_waypoints: int) -> GroundTruth:
        """A frame without reachable targets (G = N = 0)."""
        return GroundTruth(
            np.zeros((0, n_waypoints, 2), np.float32),
            np.zeros((0, n_waypoints, 2), np.float32),
            np.zeros((0, 2), np.float32),
            np.zeros(0, np.int64),
        )


@numba.njit(cache=True)
def resample_polyline(pts: np.ndarray, length: float, n: int) -> np.ndarray:
    """Resample a polyline (K, 2) from pts[0] to n points (n, 2) equally spaced by arc length.

    Point i lies at arc length (i + 1) * L / n with L = min(length, polyline length): the start
    is excluded and the last point ends the truncated path.
    """
    k = pts.shape[0]
    s = np.zeros(k)
    for i in range(1, k):
        s[i] = s[i - 1] + math.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
    total = min(length, s[k - 1])
    q = (np.arange(1, n + 1) * (total / n)).astype(np.float64)
    out = np.empty((n, 2))
    out[:, 0] = np.interp(q, s, pts[:, 0])
    out[:, 1] = np.interp(q, s, pts[:, 1])
    return out


@numba.njit(cache=True)
def _tree_paths(parent, cost, targets, origin, skip_start, length, n):
    """String-pulled, resampled tree paths (N, n, 2) in continuous (row, col) from ``origin``.

    The polyline starts at the robot's exact position ``origin``, which replaces the source
    cell's centre when the robot stands in it (``skip_start``).
    """
    out = np.empty((targets.shape[0], n, 2))
    first = 1 if skip_start else 0
    for t in range(targets.shape[0]):
        cells = trace_path(parent, targets[t, 0], targets[t, 1])
        pts = np.empty((cells.shape[0] - first + 1, 2))
        pts[0] = origin
        for i in range(first, cells.shape[0]):
            pts[i - first + 1, 0] = cells[i, 0] + 0.5
            pts[i - first + 1, 1] = cells[i, 1] + 0.5
        out[t] = resample_polyline(string_pull(cost, pts), length, n)
    return out


def view_mask(paths: np.ndarray, task: TaskSpec, behind_slack: float, end_slack_deg: float):
    """(N,) bool: which robot-frame paths (N, T, 2) stay in the view the task generates for.

    The rule (documented in docs/data.md, "Ground truth"): a path is kept when
    1. no waypoint lies more than ``behind_slack`` behind the robot (x >= -slack): it does not
       start by turning around, and never crosses behind the robot's lateral axis;
    2. its last waypoint lies within fov/2 + ``end_slack_deg`` of straight ahead.
    In between, a path may bend out of the field of view (around a building corner, into a
    side walkway) as long as it stays ahead of the robot and comes back to end inside it.
    """
    paths = np.asarray(paths, dtype=np.float64)
    if paths.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    ahead = (paths[..., 0] >= -behind_slack).all(axis=-1)
    end = paths[:, -1]
    bearing = np.degrees(np.abs(np.arctan2(end[:, 1], end[:, 0])))
    return ahead & (bearing <= task.fov_deg / 2 + end_slack_deg)


def reduce_paths(paths: np.ndarray, threshold: float) -> np.ndarray:
    """Indices (G,) ascending of a small covering subset of paths (N, T, 2): greedy set cover.

    Path i covers path j when their average Hausdorff distance is <= ``threshold``. Repeatedly
    pick the path that covers the most not-yet-covered paths; ties go to the most central one,
    i.e. the smallest summed distance to the paths it newly covers (the medoid of its group),
    then to the lower index. Every path ends up within ``threshold`` of a selected one.
    """
    n = len(paths)
    if n == 0:
        return np.zeros(0, np.int64)
    dist = pairwise_hausdorff(paths, paths)  # (N, N), symmetric, zero diagonal
    covers = dist <= threshold
    uncovered = np.ones(n, dtype=bool)
    chosen = []
    while uncovered.any():
        gain_mask = covers & uncovered[None, :]
        gain = gain_mask.sum(axis=1)
        spread = np.where(gain_mask, dist, 0.0).sum(axis=1)
        best = np.flatnonzero(gain == gain.max())
        i = int(best[np.argmin(spread[best])])
        chosen.append(i)
        uncovered &= ~covers[i]
    return np.sort(np.array(chosen, dtype=np.int64))


class GroundTruthPlanner:
    """Ground-truth trajectories of ``task`` for robot poses in one world (costmap precomputed
    once)."""

    def __init__(self, m: SemanticMap, task: TaskSpec, cfg: GroundTruthConfig | None = None):
        self.task = task
        self.cfg = cfg or GroundTruthConfig()
        c = self.cfg
        c.check_task(task)
        self.costmap = build_costmap(
            m,
            task.profile,
            task.robot_radius,
            c.planning_resolution,
            c.clearance_scale,
            c.clearance_weight,
        )
        # Any path no longer than max_detour * D costs at most (1 + w) times its length, and
        # stays within (max_detour * D + D + band) / 2 of the robot (an ellipse around it and
        # its target): the search is cut to that disc.
        d = task.horizon
        self._max_cost = c.max_detour * d * (1.0 + c.clearance_weight)
        res = self.costmap.resolution
        reach = (c.max_detour * d + d + c.target_band) / 2 + 2 * res
        self._half = int(np.ceil(min(c.crop_size / 2, reach) / res))
        k = np.arange(-self._half, self._half + 1)
        self._disc = np.hypot(k[:, None], k[None, :]) * res <= reach

    def plan(self, pose: np.ndarray) -> GroundTruth:
        """Ground truth for the robot at map-frame ``pose`` = (x, y, yaw); G = 0 if unreachable."""
        c, n = self.cfg, self.task.n_waypoints
        cm = self.costmap
        res = cm.resolution
        pose = np.asarray(pose, dtype=np.float64)
        rc = cm.frame.to_grid(pose[:2])
        h, w = cm.cost.shape
        half = self._half
        r, col = int(np.floor(rc[0])), int(np.floor(rc[1]))
        r0, r1 = max(r - half, 0), min(r + half + 1, h)
        c0, c1 = max(col - half, 0), min(col + half + 1, w)
        if r1 - r0 < 2 or c1 - c0 < 2:
            return GroundTruth.empty(n)
        disc = self._disc[r0 - r + half : r1 - r + half, c0 - col + half : c1 - col + half]
        cost = np.where(disc, cm.cost[r0:r1, c0:c1], np.float32(np.inf))
        local = rc - np.array([r0, c0])
        start = nearest_free(np.isfinite(cost), local, c.start_radius / res)
        if start is None:
            return GroundTruth.empty(n)
        search = dijkstra(cost, start, res, self._max_cost)
        cells = self._targets(search.length, cm.clearance[r0:r1, c0:c1], local, pose[2])
        if len(cells) == 0:
            return GroundTruth.empty(n)
        skip_start = start == (int(np.floor(local[0])), int(np.floor(local[1])))
        rc_paths = _tree_paths(
            search.parent, cost, cells, local, skip_start, self.task.horizon / res, n
        )
        offset = np.array([r0, c0], dtype=np.float64)
        raw = to_robot_frame(cm.frame.from_grid(rc_paths + offset), pose).astype(np.float32)
        targets = to_robot_frame(cm.frame.cell_centre(cells + offset), pose).astype(np.float32)
        keep = view_mask(raw, self.task, c.behind_slack, c.end_slack_deg) if c.view_rule else None
        if keep is None or keep.all():
            selected = reduce_paths(raw, c.merge_threshold)
            return GroundTruth(raw[selected], raw, targets, selected)
        # Some paths dropped: the covering set without the rule tells whether the frame changed.
        before = raw[reduce_paths(raw, c.merge_threshold)]
        raw, targets = raw[keep], targets[keep]
        selected = reduce_paths(raw, c.merge_threshold)
        paths = raw[selected]
        changed = paths.shape != before.shape or not np.array_equal(paths, before)
        return GroundTruth(paths, raw, targets, selected, int((~keep).sum()), bool(changed))

    def _targets(self, length, clearance, local, yaw) -> np.ndarray:
        """Target cells (N, 2) int64 in the crop, one per angular bin, ordered right to left."""
        c, d, fov = self.cfg, self.task.horizon, self.task.fov_deg
        res = self.costmap.resolution
        rmax = (d + c.target_band) / res
        h, w = length.shape
        r0, r1 = max(int(local[0] - rmax) - 1, 0), min(int(local[0] + rmax) + 2, h)
        c0, c1 = max(int(local[1] - rmax) - 1, 0), min(int(local[1] + rmax) + 2, w)
        rows, cols = np.mgrid[r0:r1, c0:c1]
        dy = (rows + 0.5 - local[0]) * res
        dx = (cols + 0.5 - local[1]) * res
        fx = np.cos(yaw) * dx + np.sin(yaw) * dy
        fy = -np.sin(yaw) * dx + np.cos(yaw) * dy
        dist = np.hypot(fx, fy)
        ang = np.degrees(np.arctan2(fy, fx))
        geo = length[r0:r1, c0:c1]
        ok = (
            (dist >= d)
            & (dist <= d + c.target_band)
            & (np.abs(ang) <= fov / 2 + 1e-9)
            & (geo <= c.max_detour * d)
        )
        if not ok.any():
            return np.zeros((0, 2), np.int64)
        bins = np.round((ang[ok] + fov / 2) / c.target_spacing_deg).astype(np.int64)
        order = np.lexsort((dist[ok], -clearance[r0:r1, c0:c1][ok], bins))
        _, first = np.unique(bins[order], return_index=True)
        pick = order[first]
        return np.stack([rows[ok][pick], cols[ok][pick]], axis=1).astype(np.int64)
