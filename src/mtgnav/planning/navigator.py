"""``Navigator``: the robot-side decision maker between a planner's K paths and the wheels.

A robot feeds it scans and odometry (``add_scan`` / ``add_odometry``, forwarded to the
planner's streaming history) and calls ``step(pose, stamp, goal)`` as often as it likes (every
control tick), with its pose (x, y, yaw) and the goal (x, y) in the map (odometry) frame; the
answer, a ``NavCommand``, is the path to follow (map frame), its next waypoint, a status and a
short reason. The rules, in the order ``step`` applies them:

- **Reached**: the goal within ``goal_radius``: "reached".
- **Memory** (``planning.memory``): a place node every few metres, dead ends, frontiers.
- **Stalled progress**: no gain of ``stall_gain`` towards the goal over ``stall_distance``
  metres driven or ``stall_time`` seconds, unless the robot is closing in on new ground (the
  goal nearer than ``stall_window`` metres of driving ago, driven within ``stall_time`` / 2 s,
  at a place first reached within them: a robot coming back from a detour is not stalled, one
  looping or standing is): the place is a dead end, and the robot drives to the best
  frontier (backtracking) instead of going on.
- **Backtracking** (a frontier chosen on stalled progress or after a full recovery turn): the
  target is a carrot ``backtrack_reach`` metres along the memory's way to the frontier (back
  along the places driven to where it was seen from, then out to it: ``PlaceGraph.way_to``),
  and the ``route`` critic holds the paths to that way. A frontier not reached within
  ``frontier_budget`` times the way's length plus ``frontier_slack`` metres of driving is
  forgotten and the robot aims at the goal again.
- **Replanning cadence**: on every n-th scan, n = round(scan rate / ``replan_hz``), except
  while turning in place or yielding, and while the follower turns the robot on the spot to
  its path (odometry under ``spin_speed`` m/s forward, over ``spin_rate`` rad/s round: a
  replan then, with the paths turning with the robot, chose the other of two branches on
  every plan and the robot spun between them for 100 s); at once (on the next scan) when the
  followed path is nearly used up (``end_margin``), a turn has finished, or the guard asks.
- **Guard** (every scan, between replans): the followed path's next metres against the newest
  scan's obstacle returns (a cheap flat-ground check, ``guard_obstacles``); at a replan the
  same check cuts every path's clear length, so a path the guard would stop on within
  ``guard_distance`` is not chosen. Returns farther than
  ``moved`` from every return of the scan before are *moving* (a pedestrian crossing or
  stepping in). The robot *yields* to moving obstacles: it slows to ``yield_speed`` when one is
  within a metre of the path ahead, stops when one is on it (within twice the guard distance),
  and waits up to ``yield_wait`` s for the path to clear before replanning round it. A static
  obstacle on the next ``guard_distance`` metres is replanned round at once (braking meanwhile
  when it lies within braking distance plus ``stop_margin``).
- **Choosing** (``planning.critics``, ``NavigatorConfig.critics`` in order, summed by
  ``planner.judge_paths``): the target is the backtracking carrot, else the route's carrot
  (``route.carrot(position, route_reach)``), else the goal (also once the goal is within
  ``route_reach``). The ``route`` critic scores each path by how far it strays from the way
  ahead (the backtracking way, else ``route.ahead(route_reach + route_beyond)``: the route
  from the robot's progress point on, beyond the carrot too), so that at a junction the branch
  the route takes wins over one that merely ends near the carrot. The route is never trusted
  over the lidar: clearance and dead-end critics veto whatever the route says.
- **Goal behind** (the target's bearing beyond the planner's ``behind_deg``): stop, turn in
  place to face it ("turning"), replan; then *committed* for ``commit_distance`` metres: no goal
  behind (the route round a building is not undone by turning back at once).
- **No clear path** (every path vetoed): with moving obstacles within ``yield_range`` the robot
  first waits for them (yielding, up to ``yield_wait`` s). Then a dead end is remembered where
  it happened and the robot turns in place by ``recovery_turn_deg`` steps ("recovering",
  towards the target's side, the same way on), replanning after each, committed while it
  recovers and for ``escape_distance`` metres of its first clear path. After
  ``max_recovery_deg`` of such turns it turns to face the best frontier and drives there (once
  per recovery); with none left: "stuck". A recovery that begins within ``resume_radius`` of
  where the last one found its clear path goes on with that one's turns instead of starting
  again at the first step (a robot that turned 45 degrees to a clear path, was drawn back
  onto the blocked heading and recovered again crept 0.2 m every 24 s for 150 s).
- **Too short a history** (the first second): "waiting".
- **Stale input** (the planner's history says "stale" at ``stamp``: no sweep for
  ``max_scan_age``, or no odometry for ``odometry_gap``, as in a lidar outage or a stalled
  driver): "waiting" with no path, whatever the mode; following resumes with fresh input.

Statuses: driving, turning, waiting, yielding, recovering, reached, stuck (``STATUSES``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from mtgnav.config import ConfigError
from mtgnav.planning.critics import CriticConfig, PathContext
from mtgnav.planning.history import HistoryError
from mtgnav.planning.memory import MemoryConfig, PlaceGraph
from mtgnav.planning.planner import Plan, Planner, judge_paths
from mtgnav.planning.route import Route as PolylineRoute
from mtgnav.planning.safety import SafetyConfig, path_clearance
from mtgnav.sensors.scan import Scan
from mtgnav.spec import SensorSpec
from mtgnav.world.grid import to_map_frame, to_robot_frame

STATUSES = ("driving", "turning", "waiting", "yielding", "recovering", "reached", "stuck")


class Route(Protocol):
    """A coarse route: the map-frame point (2,) to steer at from ``position`` (2,), or None;
    ``ahead(length)``: the route's (M, 2) map-frame points from the progress point on."""

    def carrot(self, position: np.ndarray, reach: float) -> np.ndarray | None: ...

    def ahead(self, length: float) -> np.ndarray: ...


def default_critics() -> list[CriticConfig]:
    """The navigator's critics: clearance on the next 8 m, progress, the route (or the
    backtracking way), visited places, dead ends, confidence (off) and predicted
    traversability."""
    return [
        CriticConfig("clearance", length=8.0, min_length=1.0),
        CriticConfig("dead_end", radius=6.0),
        CriticConfig("progress", weight=1.0),
        CriticConfig("route", weight=1.0, radius=15.0),
        CriticConfig("visited", weight=6.0, radius=2.5),
        CriticConfig("confidence", weight=0.0),
        CriticConfig("traversability", weight=5.0),
    ]


@dataclass
class NavigatorConfig:
    """The navigator's rules (SI units: m, s, deg); see the module docstring."""

    critics: list[CriticConfig] = field(default_factory=default_critics)
    memory: MemoryConfig = field(default_factory=MemoryConfig)
    replan_hz: float = 1.0
    goal_radius: float = 2.0
    end_margin: float = 2.0
    guard_distance: float = 3.0  # 0: no guard between replans
    stop_margin: float = 0.5  # the guard brakes when an obstacle is this close past braking
    brake_decel: float = 1.0  # [m/s^2] the robot's braking, for the guard's stopping distance
    recovery_turn_deg: float = 45.0
    max_recovery_deg: float = 360.0
    commit_distance: float = 10.0
    escape_distance: float = 10.0
    face_tolerance_deg: float = 3.0  # a turn in place ends this close to its heading
    stall_gain: float = 2.0  # progress counts when the goal comes this much closer ...
    stall_distance: float = 40.0  # ... within this much driving ...
    stall_time: float = 60.0  # ... or this many seconds ...
    stall_window: float = 10.0  # ... and none over the last this many metres driven
    backtrack_reach: float = 10.0  # [m] the carrot along the way to a frontier
    frontier_budget: float = 2.0  # a frontier is given up after budget x its way ...
    frontier_slack: float = 20.0  # ... + this many metres of driving
    route_beyond: float = 15.0  # [m] the route critic reads the route this far past the carrot
    spin_speed: float = 0.1  # [m/s] turning on the spot: slower than this forward ...
    spin_rate: float = 0.2  # [rad/s] ... and faster than this round: no cadence replan
    resume_radius: float = 2.0  # [m] a recovery this close to the last one's end goes on with it
    frontier_radius: float = 3.0  # a frontier driven to is reached this close
    yield_speed: float = 0.5  # [m/s] when a moving obstacle is on the path ahead
    yield_wait: float = 4.0  # [s] of yielding before going round (0: never yield)
    moved: float = 0.3  # an obstacle return this far from every return of the scan before moved
    yield_range: float = 8.0  # moving obstacles are looked for this far
    route_reach: float = 40.0  # [m] the carrot this far out: a 3-10 m offset route bends less

    def __post_init__(self) -> None:
        positive = ("replan_hz", "goal_radius", "recovery_turn_deg", "max_recovery_deg")
        positive += ("face_tolerance_deg", "brake_decel", "stall_gain", "stall_distance")
        positive += ("stall_time", "frontier_radius", "moved", "route_reach", "yield_range")
        positive += ("backtrack_reach", "frontier_budget")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"NavigatorConfig.{name} must be > 0, got {value!r}")
        nonneg = ("end_margin", "guard_distance", "stop_margin", "commit_distance")
        nonneg += ("escape_distance", "yield_speed", "yield_wait", "stall_window")
        nonneg += ("frontier_slack", "route_beyond", "spin_speed", "spin_rate", "resume_radius")
        for name in nonneg:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"NavigatorConfig.{name} must be >= 0, got {value!r}")
        names = [c.name for c in self.critics]
        if "clearance" not in names:
            raise ConfigError(
                f"NavigatorConfig.critics {names} must include 'clearance' (paths through "
                "visible obstacles are never taken)"
            )
        if len(set(names)) != len(names):
            raise ConfigError(f"NavigatorConfig.critics lists a critic twice: {names}")


@dataclass
class NavCommand:
    """What the robot does now.

    Attributes:
        status: one of STATUSES; reason: a short why.
        path: (P, 2) [m] map frame, the path to follow from the robot (empty unless driving
            or yielding); path_id: changes whenever the path does.
        next_waypoint: (2,) [m] map frame, the path's first point ``lookahead`` ahead, or None.
        heading: the yaw [rad] to turn to in place (turning, recovering), else None.
        max_speed: a speed cap [m/s] (yielding: slow, 0: stop), else None.
        plan: the ``Plan`` made at this step, or None when none was made.
        target: (2,) [m] map frame, the point the progress critic aims at, or None.
    """

    status: str
    reason: str
    path: np.ndarray
    path_id: int
    next_waypoint: np.ndarray | None = None
    heading: float | None = None
    max_speed: float | None = None
    plan: Plan | None = None
    target: np.ndarray | None = None
    chosen: int | None = None
    vetoed: np.ndarray | None = None  # (K,) bool of ``plan``: hard-vetoed (blocked)
    committed: bool = False  # ``plan`` was judged with no goal behind
    plan_status: str | None = None  # ``plan``'s status as judged (planner.STATUSES)
    plan_ms: float | None = None  # wall time of ``Planner.plan`` for ``plan`` [ms]


def guard_obstacles(
    scan: Scan, sensor: SensorSpec, safety: SafetyConfig, reach: float
) -> np.ndarray:
    """Robot-frame (M, 2) [m] returns of one scan within ``reach`` of the robot that stand
    between ``safety.obstacle_height`` and ``safety.max_height`` above the ground under the
    robot (flat ground assumed: the cheap check between replans), beyond
    ``safety.ignore_within``."""
    pts = scan.points()
    z = pts[:, 2] + sensor.mount_height
    r = np.hypot(pts[:, 0], pts[:, 1])
    keep = (z > safety.obstacle_height) & (z < safety.max_height)
    keep &= (r > safety.ignore_within) & (r < reach)
    return pts[keep, :2].astype(np.float64)


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length (P,) [m] of a polyline (P, 2)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def cut_path(path: np.ndarray, length: float) -> np.ndarray:
    """The first ``length`` [m] of a polyline (P, 2) (its end interpolated), at least 2 points."""
    s = arc_length(path)
    keep = path[s < length]
    end = np.array([np.interp(min(length, s[-1]), s, path[:, i]) for i in range(2)])
    return np.vstack([keep, end[None]]) if len(keep) else np.vstack([path[:1], end[None]])


def way_route(points: np.ndarray) -> PolylineRoute:
    """The way (M, 2) [m] to a frontier as a route of its own (a single point: a 1 mm one)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if np.hypot(*np.diff(pts, axis=0).T).sum() < 1e-6:
        pts = np.vstack([pts[:1], pts[-1:] + 1e-3])
    return PolylineRoute(pts, where="backtracking way")


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class Navigator:
    """Planner + rules + memory: ``step(pose, stamp, goal) -> NavCommand`` (module docstring).

    ``route``: anything with ``carrot(position (2,), reach) -> (2,) | None`` (``Route``).
    """

    def __init__(
        self, planner: Planner, config: NavigatorConfig | None = None, route: Route | None = None
    ) -> None:
        self.planner = planner
        self.config = config or NavigatorConfig()
        self.route = route
        self.critics = [c.build() for c in self.config.critics]
        self.memory = PlaceGraph(self.config.memory)
        self.every = max(1, round(1.0 / (self.config.replan_hz * planner.sensor.scan_period)))
        self._reset_state()

    def reset(self, route: Route | None = None) -> None:
        """A new run (a new goal): the planner's history, the memory and every rule's state
        start afresh, with ``route`` as the route (None: none)."""
        self.planner.reset()
        self.memory.reset()
        self.route = route
        self._reset_state()

    def _reset_state(self) -> None:
        self.mode = "wait"  # wait | follow | turn
        self.path = np.zeros((0, 2))
        self.path_s = np.zeros(0)
        self.path_index = 0
        self.path_id = 0
        self.target_yaw = 0.0
        self.turn_kind = "turning"
        self.turned = 0.0  # recovery turning since the last clear plan [deg]
        self.side, self.recovery_yaw = 1.0, 0.0
        self.resume: tuple[np.ndarray, float] | None = None  # (where, degrees) of the last recovery
        self.commit_left = 0.0
        self.frontier: np.ndarray | None = None  # map-frame frontier being driven to
        self.way: PolylineRoute | None = None  # the way to it
        self.frontier_left = 0.0  # [m] of driving before the frontier is given up
        self.trail: list[tuple[float, float, float]] = []  # (odometer, goal distance, stamp)
        self.tried_frontier = False  # this recovery has turned to a frontier already
        self.replan_now = True
        self.hold = False
        self.yield_since: float | None = None
        self.since_plan = self.every  # plan on the first scan the history allows
        self.scans, self.scans_seen = 0, 0
        self.v = self.w = 0.0  # newest odometry
        self.odometer = 0.0
        self.last_xy: np.ndarray | None = None
        self.best, self.best_odo, self.best_t = math.inf, 0.0, None
        self.prev_obstacles = np.zeros((0, 2))  # map frame, the previous scan's guard returns
        self.obstacles = self.moving = np.zeros((0, 2))  # robot frame, the newest scan's
        self.slow = False
        self.stamp = 0.0
        self.plan_ms = 0.0
        self.stuck = False
        self.reason = "waiting for the first scans"
        self.last: tuple | None = None  # (plan, chosen, vetoed, committed, status), newest
        self.target: np.ndarray | None = None  # map frame, what the newest plan aimed at

    # Streaming.
    def add_scan(self, cloud, stamp: float) -> None:
        """Forward a sweep to the planner's history (``Planner.add_scan``)."""
        self.planner.add_scan(cloud, stamp)
        self.scans += 1

    def add_odometry(self, v: float, w: float, stamp: float) -> None:
        """Forward a velocity reading to the planner's history (``Planner.add_odometry``)."""
        self.planner.add_odometry(v, w, stamp)
        self.v, self.w = float(v), float(w)

    # Deciding.
    def step(self, pose, stamp: float, goal) -> NavCommand:
        """The command for the robot at map-frame ``pose`` (x, y, yaw) at ``stamp`` [s] going
        to map-frame ``goal`` (x, y); see the module docstring for the rules."""
        pose = np.asarray(pose, dtype=np.float64).reshape(3)
        goal = np.asarray(goal, dtype=np.float64).reshape(2)
        cfg = self.config
        self.stamp = stamp
        self._advance(pose, stamp, goal)
        if math.dist(pose[:2], goal) <= cfg.goal_radius:
            self.mode = "wait"
            return self._command("reached", f"the goal is within {cfg.goal_radius:g} m")
        if self.stuck:
            return self._command("stuck", self.reason)
        if self.planner.history.status(now=stamp) == "stale":
            return self._command("waiting", "stale input (no fresh lidar sweep or odometry)")
        plan = None
        if self.scans > self.scans_seen:
            self.since_plan += self.scans - self.scans_seen
            self.scans_seen = self.scans
            self._sense(pose, self.planner.history.newest_scan)
            self._guard(pose, stamp)
            due = self.since_plan >= self.every and self.mode != "turn" and not self._yielding()
            due = due and not (abs(self.v) < cfg.spin_speed and abs(self.w) > cfg.spin_rate)
            if self.replan_now or due:
                plan = self._plan(pose, goal)
                if plan is not None:
                    self.since_plan = 0
                    self._guard(pose, stamp)  # hold or not on the new path
            if self.stuck:
                return self._command("stuck", self.reason, plan)
        if self.mode == "turn":
            err = abs(_wrap(self.target_yaw - pose[2]))
            if err < math.radians(cfg.face_tolerance_deg) and abs(self.w) < 0.1:
                self.mode, self.replan_now = "wait", True
        elif self.mode == "follow" and self._remaining(pose) < cfg.end_margin:
            self.replan_now = True
        return self._command(None, self.reason, plan)

    def _yielding(self) -> bool:
        return self.yield_since is not None

    def _advance(self, pose: np.ndarray, stamp: float, goal: np.ndarray) -> None:
        """Odometer, memory, commitment, frontier reached and stalled progress."""
        cfg = self.config
        xy = pose[:2]
        moved = 0.0
        if self.last_xy is not None:
            moved = math.dist(xy, self.last_xy)
            self.odometer += moved
            self.commit_left = max(self.commit_left - moved, 0.0)
        self.last_xy = xy.copy()
        self.memory.visit(xy, self.odometer)
        if self.frontier is not None:
            self.frontier_left -= moved
            if math.dist(xy, self.frontier) <= cfg.frontier_radius:
                self._drop_frontier("reached the branch it backtracked to")
            elif self.frontier_left <= 0:
                self._drop_frontier("the branch it backtracked to is out of reach: the goal")
        d = math.dist(xy, goal)
        self.trail.append((self.odometer, d, stamp))
        while len(self.trail) > 2 and self.trail[1][0] < self.odometer - cfg.stall_window:
            self.trail.pop(0)
        # closing in again on new ground (not a loop over places driven before)
        fresh = self.memory.made_at[self.memory.current] > self.odometer - cfg.stall_window
        recent = stamp - self.trail[0][2] < cfg.stall_time / 2  # the window driven, not stood
        approaching = fresh and recent and d < self.trail[0][1] - cfg.stall_gain / 2
        if self.best_t is None or d < self.best - cfg.stall_gain:
            self.best, self.best_odo, self.best_t = d, self.odometer, stamp
        elif not approaching and (
            self.odometer - self.best_odo > cfg.stall_distance
            or stamp - self.best_t > cfg.stall_time
        ):
            self.memory.add_dead_end(xy)
            self.best, self.best_odo, self.best_t = d, self.odometer, stamp
            if self.frontier is not None:
                self.memory.forget_frontier(self.frontier)
            if self._set_frontier(self.memory.best_frontier(xy, goal)):
                self.reason = "no progress: backtracking to the best unexplored branch"
                self.replan_now = True
            else:
                self.reason = "no progress and no unexplored branch left: on to the goal"

    def _set_frontier(self, frontier: np.ndarray | None) -> bool:
        """Drive to ``frontier`` (map frame) along the memory's way to it; False for None."""
        self.frontier, self.way = frontier, None
        if frontier is None:
            return False
        way = self.memory.way_to(frontier)
        if self.last_xy is not None:
            way = np.vstack([self.last_xy[None], way])
        self.way = way_route(way)
        self.frontier_left = (
            self.config.frontier_budget * self.way.length + self.config.frontier_slack
        )
        return True

    def _drop_frontier(self, reason: str) -> None:
        self.memory.forget_frontier(self.frontier)
        self.frontier, self.way = None, None
        self.reason = reason
        self.replan_now = True

    def _target(self, pose: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(map-frame point the progress critic aims at: backtracking carrot, route carrot or
        goal; the (M, 2) map-frame way ahead for the route critic, or None)."""
        cfg = self.config
        if self.frontier is not None:
            if self.way is not None:
                carrot = self.way.carrot(pose[:2].copy(), cfg.backtrack_reach)
                if carrot is not None:
                    return carrot, self.way.ahead(cfg.backtrack_reach + cfg.route_beyond)
            return self.frontier, None
        if self.route is not None and math.dist(pose[:2], goal) > cfg.route_reach:
            carrot = self.route.carrot(pose[:2].copy(), cfg.route_reach)
            if carrot is not None:
                ahead = self.route.ahead(cfg.route_reach + cfg.route_beyond)
                return np.asarray(carrot, dtype=np.float64).reshape(2), np.asarray(ahead)
        return goal, None

    def _remaining(self, pose: np.ndarray) -> float:
        """Arc length [m] of the followed path left beyond the point nearest the robot."""
        if len(self.path) < 2:
            return 0.0
        s, i = self.path_s, self.path_index
        window = np.flatnonzero((s >= s[i]) & (s <= s[i] + 3.0))
        d = np.hypot(*(self.path[window] - pose[:2]).T)
        self.path_index = int(window[np.argmin(d)])
        return float(s[-1] - s[self.path_index])

    def _plan(self, pose: np.ndarray, goal: np.ndarray) -> Plan | None:
        """Plan from the newest scan and set the mode by the module's rules."""
        cfg = self.config
        committed = self.commit_left > 0 or self.turned > 0
        target, way = self._target(pose, goal)
        self.target = target.copy()
        target_r = to_robot_frame(target, pose)
        way_r = None if way is None else to_robot_frame(way.reshape(-1, 2), pose)
        began = time.perf_counter()
        try:
            plan = self.planner.plan(goal=target_r)
            self.plan_ms = 1e3 * (time.perf_counter() - began)
        except HistoryError:  # the first scans: too short a history, stand still
            self.reason = "waiting for the history to fill"
            return None
        self.replan_now = False
        rule = self.planner.config
        if committed:
            rule = replace(rule, behind_deg=180.0)
        raw = plan.raw_trajectories.astype(np.float64)
        clear = self._guarded(raw, plan.clear_length)
        ctx = PathContext(
            trajectories=raw,
            clear_length=clear,
            path_length=plan.path_length,
            target=target_r,
            confidence=plan.confidence,
            offwalk=getattr(plan, "offwalk", None),
            route=way_r,
            visited=to_robot_frame(self.memory.visited(self.odometer), pose).reshape(-1, 2),
            dead_ends=to_robot_frame(np.asarray(self.memory.dead_ends).reshape(-1, 2), pose),
        )
        status, chosen, cost, hard = judge_paths(ctx, self.critics, rule, target_r)
        self.last = (plan, chosen, hard, committed, status)
        if status == "goal_reached":  # the target (a frontier) reached: aim further
            if self.frontier is not None:
                self._drop_frontier("reached the branch it backtracked to")
            self.mode, self.replan_now = "wait", True
        elif status == "ok":
            self._follow(plan, chosen, cost, pose, float(clear[chosen]))
        elif status == "goal_behind":
            self.target_yaw = pose[2] + math.atan2(target_r[1], target_r[0])
            self.mode, self.turn_kind = "turn", "turning"
            self.commit_left = cfg.commit_distance
            self.reason = "the target is behind: turning in place to face it"
        elif status == "no_clear_path":
            self._recover(pose, goal, target_r)
        else:
            self.mode, self.replan_now = "wait", True
            self.reason = f"planner status {status}"
        return plan

    def _guarded(self, trajs: np.ndarray, clear: np.ndarray) -> np.ndarray:
        """The plan's clear lengths (K,) [m], cut where the guard's check of the newest scan
        finds an obstacle within ``guard_distance`` on a path (``trajs`` (K, T, 2)): a path the
        guard would stop on at once is not taken (else the robot stands on a path it is told
        to drive, replanning the same one)."""
        cfg = self.config
        if cfg.guard_distance <= 0 or len(self.obstacles) == 0:
            return clear
        radius = self.planner.task.robot_radius
        g, _, _ = path_clearance(trajs, self.obstacles, radius, self.planner.config.safety.step)
        return np.where(g < cfg.guard_distance, np.minimum(clear, g), clear)

    def _follow(
        self, plan: Plan, chosen: int, cost: np.ndarray, pose: np.ndarray, clear: float
    ) -> None:
        cfg = self.config
        path = np.vstack([np.zeros((1, 2)), plan.trajectories[chosen]])
        path = cut_path(path, clear)  # up to its first obstacle
        self.path = to_map_frame(path, pose)
        self.path_s = arc_length(self.path)
        self.path_index = 0
        self.path_id += 1
        self.mode = "follow"
        allowed = np.flatnonzero(np.isfinite(cost))
        ends = to_map_frame(plan.raw_trajectories[allowed, -1].astype(np.float64), pose)
        far = np.hypot(*(ends - self.path[-1]).T) > cfg.memory.frontier_gap
        self.memory.add_frontiers(ends[far])
        n_clear = len(allowed)
        self.reason = f"following path {chosen} ({n_clear} of {len(cost)} allowed)"
        if self.frontier is not None:
            self.reason += ", backtracking to a frontier"
        if self.turned > 0:  # the first clear plan of a recovery: escape, committed
            self.resume = (pose[:2].copy(), self.turned)
            self.commit_left = max(self.commit_left, cfg.escape_distance)
            self.turned = 0.0
        self.tried_frontier = False

    def _recover(self, pose: np.ndarray, goal: np.ndarray, target_r: np.ndarray) -> None:
        cfg = self.config
        moving = np.hypot(*self.moving.T) < cfg.yield_range if len(self.moving) else []
        if cfg.yield_wait > 0 and np.sum(moving) >= 3 and self.turned == 0:
            if self.yield_since is None:
                self.yield_since = self.stamp
            if self.stamp - self.yield_since < cfg.yield_wait:  # people in the way: wait
                self.mode, self.replan_now = "wait", True
                self.reason = "no clear path past moving obstacles: waiting for them"
                return
        self.yield_since = None
        if self.turned == 0:
            self.memory.add_dead_end(pose[:2])
        if self.turned >= cfg.max_recovery_deg - 1e-9:
            frontier = None if self.tried_frontier else self.memory.best_frontier(pose[:2], goal)
            if frontier is None:
                self.stuck = True
                self.reason = f"no clear path after turning {self.turned:.0f} deg"
                return
            self.tried_frontier, self.turned = True, 0.0
            self._set_frontier(frontier)
            rel = to_robot_frame(frontier, pose)
            self.target_yaw = pose[2] + math.atan2(rel[1], rel[0])
            self.mode, self.turn_kind = "turn", "recovering"
            self.commit_left = max(self.commit_left, cfg.escape_distance)
            self.reason = (
                f"dead end: turning to the best unexplored branch "
                f"{math.dist(pose[:2], frontier):.0f} m away"
            )
            return
        again = self.resume is not None and math.dist(pose[:2], self.resume[0]) < cfg.resume_radius
        if self.turned == 0 and again:  # back where the last one ended: go on with its turns
            self.turned = self.resume[1]
        elif self.turned == 0:  # a new recovery: turn towards the target's side, from here on
            self.side = 1.0 if target_r[1] >= 0 else -1.0
            self.recovery_yaw = float(pose[2])
        self.turned += cfg.recovery_turn_deg
        self.target_yaw = self.recovery_yaw + self.side * math.radians(self.turned)
        self.mode, self.turn_kind = "turn", "recovering"
        self.reason = (
            f"no clear path: recovery turn {self.turned:.0f} of {cfg.max_recovery_deg:.0f} deg"
        )

    def _sense(self, pose: np.ndarray, scan: Scan | None) -> None:
        """The newest scan's obstacle returns near the robot (robot frame) and those of them
        that moved: farther than ``moved`` from every return of the scan before (map frame)."""
        cfg = self.config
        if scan is None:
            self.obstacles = self.moving = np.zeros((0, 2))
            return
        radius = self.planner.task.robot_radius
        reach = max(cfg.yield_range, 2.0 * cfg.guard_distance) + radius
        obstacles = guard_obstacles(scan, self.planner.sensor, self.planner.config.safety, reach)
        here = to_map_frame(obstacles, pose)
        previous, self.prev_obstacles = self.prev_obstacles, here
        self.obstacles = obstacles
        inner = np.hypot(*obstacles.T) < reach - 1.0  # the previous scan saw this far too
        if len(previous) == 0 or len(obstacles) == 0:
            self.moving = obstacles[:0]
            return
        tree = cKDTree(previous)
        gap, _ = tree.query(here, distance_upper_bound=cfg.moved)
        self.moving = obstacles[inner & ~np.isfinite(gap)]

    def _guard(self, pose: np.ndarray, stamp: float) -> None:
        """Check the followed path's next metres against the newest scan: yield to a moving
        obstacle (slow near it, stop and wait when it is on the path), replan round a static
        one, brake for either when it is close."""
        cfg = self.config
        self.hold, self.slow = False, False
        if cfg.guard_distance <= 0 or self.mode != "follow" or len(self.path) < 2:
            if self.mode == "follow":
                self.yield_since = None
            return
        v = max(self.v, 0.0)
        stop = v * v / (2.0 * cfg.brake_decel) + cfg.stop_margin
        reach = max(cfg.guard_distance, stop)
        radius = self.planner.task.robot_radius
        step = self.planner.config.safety.step
        self._remaining(pose)
        ahead = np.vstack([pose[None, :2], self.path[self.path_index + 1 :]])
        ahead = to_robot_frame(cut_path(ahead, 2.0 * reach), pose)
        clear, length, _ = path_clearance(ahead[1:][None], self.obstacles, radius, step)
        blocked = bool(clear[0] < min(length[0], cfg.guard_distance) - 1e-9)
        self.hold = bool(clear[0] < min(length[0], stop) - 1e-9)
        reach2 = min(length[0], 2.0 * reach)
        moving_on = path_clearance(ahead[1:][None], self.moving, radius, step)[0][0]
        can_yield = cfg.yield_wait > 0 and len(self.moving) >= 3
        if can_yield and moving_on < reach2 - 1e-9:
            # A moving obstacle on the path ahead: stop and wait for it, then go round.
            self.hold = True
            if self.yield_since is None:
                self.yield_since = stamp
            if stamp - self.yield_since < cfg.yield_wait:
                self.reason = "yielding to an obstacle moving on the path ahead"
                return
            self.reason = f"waited {cfg.yield_wait:g} s: going round"
            self.yield_since = None
            self.replan_now = True
            return
        self.yield_since = None
        if blocked:
            self.replan_now = True  # a static obstacle: go round it
            return
        near = path_clearance(ahead[1:][None], self.moving, radius + 1.0, step)[0][0]
        self.slow = can_yield and near < reach2 - 1e-9  # moving beside the path: slow down

    def _command(self, status: str | None, reason: str, plan: Plan | None = None) -> NavCommand:
        """The NavCommand of the current mode (``status`` overrides it)."""
        cfg = self.config
        empty = np.zeros((0, 2))
        last = self.last if plan is not None else None
        extra = {}
        if last is not None and last[0] is plan:
            keys = ("chosen", "vetoed", "committed", "plan_status")
            extra = dict(zip(keys, last[1:], strict=True)) | {"plan_ms": self.plan_ms}
        target = None if status in ("reached", "stuck") else self.target
        base = {"reason": reason, "plan": plan, "target": target, **extra}
        if status is not None:
            return NavCommand(status, path=empty, path_id=self.path_id, **base)
        if self.mode == "turn":
            return NavCommand(self.turn_kind, path=empty, path_id=self.path_id,
                              heading=self.target_yaw, **base)  # fmt: skip
        if self.mode != "follow":
            kind = "yielding" if self._yielding() else "waiting"
            return NavCommand(kind, max_speed=0.0, path=empty, path_id=self.path_id, **base)
        path = self.path[self.path_index :]
        nxt = path[min(1, len(path) - 1)] if len(path) else None
        far = np.flatnonzero(np.hypot(*(path - path[0]).T) >= self.planner.config.lookahead)
        if len(far):
            nxt = path[far[0]]
        if self._yielding() or self.slow:
            cap = 0.0 if self.hold else cfg.yield_speed
            return NavCommand("yielding", path=self.path, path_id=self.path_id,
                              next_waypoint=nxt, max_speed=cap, **base)  # fmt: skip
        cap = 0.0 if self.hold else None
        return NavCommand("driving", path=self.path, path_id=self.path_id, next_waypoint=nxt,
                          max_speed=cap, **base)  # fmt: skip
