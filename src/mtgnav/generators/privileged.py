"""Generators that drive with what the navigation loop tells them besides the observation.

Both are ordinary ``TrajectoryGenerator`` objects behind ``mtgnav.planning.Planner`` (so they
are checked and chosen like every other generator) with one extra hook, ``observe(pose,
goal)``, that the loop calls just before each ``Planner.plan``:

- ``GroundTruthOracle`` (``map-oracle``; needs the map and the goal): the ground-truth paths at
  the robot's true pose, from the ``GroundTruthPlanner`` on the true map: the upper bound on
  what a generator could give;
- ``StraightToGoal`` (``beeline``; needs the goal): the straight line of the task's
  horizon towards the goal, its bearing clipped to the field of view (K copies): a beeline
  with the planner's checks.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Protocol, runtime_checkable

import numpy as np

from mtgnav.generators.api import Generated
from mtgnav.groundtruth import GroundTruthConfig, GroundTruthPlanner
from mtgnav.groundtruth.paths import resample_polyline
from mtgnav.groundtruth.planner import dijkstra, nearest_free, string_pull, trace_path
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import SemanticMap, to_robot_frame


@runtime_checkable
class Privileged(Protocol):
    """A generator that is told the robot's map-frame pose (3,) and goal (2,) before a plan."""

    def observe(self, pose: np.ndarray, goal: np.ndarray) -> None: ...


class GroundTruthOracle:
    """The ground truth at the pose last observed, repeated cyclically to K paths.

    The ground truth leads to targets at the horizon, so it has no path to a goal closer than
    that at the end of a dead end; when the goal lies within twice the horizon and is reachable
    within the ground truth's detour limit, the oracle's first path is the cost-optimal path
    towards the goal itself (its first horizon metres, T waypoints). Where nothing is reachable
    (facing a wall or a dead end) it returns K paths of zero length, which the loop treats like
    "no clear path".
    """

    name = "map-oracle"

    def __init__(
        self,
        world: SemanticMap,
        task: TaskSpec,
        cfg: GroundTruthConfig | None = None,
        margin: float = 0.2,
    ):
        self.task = task
        # Planned with ``margin`` [m] more clearance than the robot's radius, for the follower's
        # tracking error: the training ground truth may graze walls at the radius itself.
        self.planner = GroundTruthPlanner(
            world, replace(task, robot_radius=task.robot_radius + margin), cfg
        )
        self.pose = np.zeros(3)
        self.goal = np.full(2, np.inf)

    @classmethod
    def registered(
        cls,
        name: str,
        task: TaskSpec | None = None,
        sensor: SensorSpec | None = None,
        world: SemanticMap | None = None,
    ) -> GroundTruthOracle:
        """The registry's factory: the oracle on the true map ``world`` for ``task``."""
        return cls(world, task or TaskSpec())

    def observe(self, pose: np.ndarray, goal: np.ndarray) -> None:
        self.pose = np.asarray(pose, dtype=np.float64)
        self.goal = np.asarray(goal, dtype=np.float64)

    def generate(self, obs: Observation) -> Generated:
        paths = self.planner.plan(self.pose).paths  # (G, T, 2)
        to_goal = self._path_to_goal()
        if to_goal is not None:
            paths = np.concatenate([to_goal[None], paths])
        k, t = self.task.k, self.task.n_waypoints
        if len(paths) == 0:
            return Generated(np.zeros((k, t, 2), np.float32))
        return Generated(paths[np.arange(k) % len(paths)])

    def _path_to_goal(self) -> np.ndarray | None:
        """(T, 2) robot-frame path towards a goal within twice the horizon, or None."""
        d = self.task.horizon
        if math.dist(self.pose[:2], self.goal) > 2 * d:
            return None
        cm, cfg = self.planner.costmap, self.planner.cfg
        res = cm.resolution
        half = int(math.ceil(2.5 * d / res))
        rc = cm.frame.to_grid(self.pose[:2])
        r, c = int(rc[0]), int(rc[1])
        r0, c0 = max(r - half, 0), max(c - half, 0)
        cost = cm.cost[r0 : r + half + 1, c0 : c + half + 1]
        local = rc - (r0, c0)
        start = nearest_free(np.isfinite(cost), local, cfg.start_radius / res)
        goal = cm.frame.world_to_cell(self.goal) - (r0, c0)
        if start is None or not (0 <= goal[0] < cost.shape[0] and 0 <= goal[1] < cost.shape[1]):
            return None
        limit = cfg.max_detour * 2 * d * (1.0 + cfg.clearance_weight)
        search = dijkstra(cost, start, res, limit)
        if not np.isfinite(search.length[goal[0], goal[1]]):
            return None
        cells = trace_path(search.parent, int(goal[0]), int(goal[1]))
        pulled = string_pull(cost, np.vstack([local[None], cells[1:] + 0.5]))
        xy = to_robot_frame(cm.frame.from_grid(pulled + (r0, c0)), self.pose)
        return resample_polyline(xy, d, self.task.n_waypoints).astype(np.float32)


class StraightToGoal:
    """K copies of the straight line towards the goal over the task's horizon [m], its bearing
    clipped to +-half the field of view."""

    name = "beeline"

    def __init__(self, task: TaskSpec):
        self.task = task
        self.bearing = 0.0

    @classmethod
    def registered(
        cls, name: str, task: TaskSpec | None = None, sensor: SensorSpec | None = None
    ) -> StraightToGoal:
        """The registry's factory: the line for ``task`` (None: the defaults)."""
        return cls(task or TaskSpec())

    def observe(self, pose: np.ndarray, goal: np.ndarray) -> None:
        rel = to_robot_frame(np.asarray(goal, dtype=np.float64), pose)
        half = self.task.half_fov
        self.bearing = float(np.clip(math.atan2(rel[1], rel[0]), -half, half))

    def generate(self, obs: Observation) -> Generated:
        t = self.task
        s = t.horizon * np.arange(1, t.n_waypoints + 1) / t.n_waypoints
        line = np.stack([s * math.cos(self.bearing), s * math.sin(self.bearing)], axis=-1)
        return Generated(np.repeat(line[None], t.k, axis=0).astype(np.float32))
