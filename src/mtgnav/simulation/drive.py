"""A simulated robot that drives random routes through a world, with noisy wheel odometry.

The robot is a unicycle (x, y, yaw; linear speed v, yaw rate w) stepped at ``sim_rate``. It
picks a random goal reachable on the inflated traversable area (the task's profile and robot
radius), plans a clearance-weighted route with the ground truth's Dijkstra and follows it with
pure pursuit, changing its cruise
speed now and then, slowing for turns, turning in place when the route doubles back and
stopping at random. Near the end of a route the next goal is planned from the route's end,
preferring goals ahead so that the robot keeps moving; when only a U-turn is possible it
stops at the end first. Odometry reports the executed (v, w) plus noise every
``SensorSpec.velocity_period``; lidar frames are stamped every ``SensorSpec.scan_period`` from
``first_lidar_time`` on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.groundtruth.planner import Costmap, build_costmap, dijkstra, string_pull, trace_path
from mtgnav.simulation.vehicle import (
    VehicleConfig,
    data_vehicle,
    follow_route,
    point_at,
    turn_speed_cap,
)
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import MapError, SemanticMap

_GOAL_TOLERANCE = 0.5  # [m] a route that ends in a stop is done this close to its end


@dataclass
class RobotConfig:
    """Motion, noise and routing of the simulated robot (SI units: m, s, rad); its sensor
    timing is the ``SensorSpec``'s, its profile and radius the ``TaskSpec``'s.

    Its limits, noise and lookahead are its ``vehicle``'s (the ``VehicleConfig`` shared with
    the closed loop, with the data drives' follower settings ``DATA_FOLLOWER`` and the top
    cruise speed as its speed limit). They stay keys of this config because the dataset id
    hashes them as they are.
    """

    speed_range: tuple[float, float] = (1.0, 2.0)  # cruise speed [m/s]
    speed_change_interval: float = 5.0  # mean time between cruise speed changes [s]
    max_yaw_rate: float = 1.0  # [rad/s]
    max_accel: float = 1.0  # [m/s^2]
    max_yaw_accel: float = 2.0  # [rad/s^2]
    stop_rate: float = 0.02  # random stops per second
    stop_duration: tuple[float, float] = (1.0, 4.0)  # [s]
    sim_rate: float = 30.0  # [Hz]; a multiple of the sensor's odometry and lidar rates
    first_lidar_time: float = 1.0  # [s]; n_velocities readings must precede the first frame
    odom_noise: tuple[float, float] = (0.02, 0.01)  # measurement std of (v [m/s], w [rad/s])
    process_noise: tuple[float, float] = (0.02, 0.02)  # executed-velocity std (v, w)
    goal_distance: tuple[float, float] = (30.0, 80.0)  # route length range [m]
    lookahead: float = 2.0  # pure-pursuit lookahead [m]
    planning_resolution: float = 0.2  # [m], a multiple of the map resolution
    clearance_scale: float = 1.0  # [m], as in GroundTruthConfig
    clearance_weight: float = 2.0

    def __post_init__(self) -> None:
        def fail(msg: str) -> None:
            raise ConfigError(f"RobotConfig.{msg}")

        for name in ("speed_range", "stop_duration", "goal_distance"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                fail(f"{name} must satisfy 0 <= low <= high, got {(lo, hi)}")
        if self.speed_range[1] <= 0:
            fail(f"speed_range must allow motion, got {self.speed_range}")
        positive = (
            "speed_change_interval",
            "max_yaw_rate",
            "max_accel",
            "max_yaw_accel",
            "sim_rate",
            "lookahead",
            "planning_resolution",
            "clearance_scale",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                fail(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("stop_rate", "clearance_weight", "first_lidar_time"):
            if not getattr(self, name) >= 0:
                fail(f"{name} must be >= 0, got {getattr(self, name)}")
        if min(self.odom_noise) < 0 or min(self.process_noise) < 0:
            fail("odom_noise and process_noise must be >= 0")

    @property
    def vehicle(self) -> VehicleConfig:
        """The data drives' vehicle: these limits and noise, the data follower."""
        return data_vehicle(
            max_speed=self.speed_range[1],
            max_accel=self.max_accel,
            max_yaw_rate=self.max_yaw_rate,
            max_yaw_accel=self.max_yaw_accel,
            process_noise=self.process_noise,
            odom_noise=self.odom_noise,
            lookahead=self.lookahead,
        )

    def check_sensor(self, sensor: SensorSpec) -> None:
        """Raise ConfigError unless the simulation can produce ``sensor``'s timing: whole ticks
        per scan and odometry period, and ``n_velocities`` readings before the first scan."""
        for name in ("scan_period", "velocity_period"):
            ticks = self.sim_rate * getattr(sensor, name)
            if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
                raise ConfigError(
                    f"RobotConfig.sim_rate {self.sim_rate} Hz must be an integer multiple of the "
                    f"sensor's rate: sensor.{name} {getattr(sensor, name):g} s is {ticks:g} ticks"
                )
        needed = (sensor.n_velocities - 1) * sensor.velocity_period
        if self.first_lidar_time < needed - 1e-9:
            raise ConfigError(
                f"RobotConfig.first_lidar_time {self.first_lidar_time} s leaves fewer than "
                f"sensor.n_velocities = {sensor.n_velocities} odometry readings before the first "
                f"lidar frame (needs >= {needed:g} s)"
            )


@dataclass
class Drive:
    """One simulated drive (times [s], poses (x [m], y [m], yaw [rad]) in the map frame).

    Attributes:
        t: (N,) simulation times at sim_rate, from 0.
        poses: (N, 3) true poses.
        odom_t: (M,) odometry times, one every velocity_period.
        odom: (M, 2) measured (v [m/s], w [rad/s]).
        lidar_t: (L,) lidar frame times, the first at first_lidar_time.
        lidar_poses: (L, 3) true poses at lidar_t.
    """

    t: np.ndarray
    poses: np.ndarray
    odom_t: np.ndarray
    odom: np.ndarray
    lidar_t: np.ndarray
    lidar_poses: np.ndarray


class _Router:
    """Random goals and routes on the inflated costmap of one world."""

    def __init__(
        self, m: SemanticMap, cfg: RobotConfig, task: TaskSpec, rng: np.random.Generator
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self.cm: Costmap = build_costmap(
            m,
            task.profile,
            task.robot_radius,
            cfg.planning_resolution,
            cfg.clearance_scale,
            cfg.clearance_weight,
        )
        if not self.cm.free.any():
            raise MapError(
                f"{m.name}: no traversable cell for profile {task.profile!r} is at least "
                f"task.robot_radius {task.robot_radius} m away from non-traversable ones"
            )
        self.max_cost = cfg.goal_distance[1] * (1.0 + cfg.clearance_weight)
        self.min_route = cfg.lookahead + 1.0

    def first_route(self, attempts: int = 20) -> np.ndarray:
        """Route (P, 2) from a random free cell; retries cells in pockets too small to drive."""
        free = np.flatnonzero(self.cm.free)
        w = self.cm.cost.shape[1]
        for _ in range(attempts - 1):
            cell = int(self.rng.choice(free))
            try:
                return self.route((cell // w, cell % w), None)[0]
            except MapError:
                continue
        cell = int(self.rng.choice(free))
        return self.route((cell // w, cell % w), None)[0]

    def route(self, src: tuple[int, int], heading: float | None) -> tuple[np.ndarray, bool]:
        """Route (P, 2) map frame from cell ``src`` to a random goal, and whether it goes ahead.

        With a ``heading``, goals are first sought with the half disc behind the source
        blocked; when that leaves nowhere to go or the route still doubles back (a hairpin
        around the blocked half disc), any direction is allowed. "Ahead" means the route's
        first metres stay within 100 degrees of ``heading``; otherwise the robot must stop and
        turn.
        """
        for blocked in [True, False] if heading is not None else [False]:
            search = self._search(src, heading if blocked else None)
            length = search.length
            lo, hi = self.cfg.goal_distance
            cand = np.flatnonzero((length >= max(lo, self.min_route)) & (length <= hi))
            if cand.size == 0:
                far = length[np.isfinite(length)].max()
                if far < self.min_route:
                    continue
                cand = np.flatnonzero(np.isfinite(length) & (length >= 0.5 * far))
            goal = int(self.rng.choice(cand))
            w = self.cm.cost.shape[1]
            cells = trace_path(search.parent, goal // w, goal % w)
            pulled = string_pull(self.cm.cost, (cells + 0.5).astype(np.float64))
            route = _densify(self.cm.frame.from_grid(pulled), self.cm.resolution)
            ahead = heading is not None and _goes_ahead(route, heading, 2 * self.cfg.lookahead)
            if ahead or not blocked:
                return route, ahead
        raise MapError(
            f"the traversable area around {self.cm.frame.cell_centre(src)} is too "
            f"small to drive: no goal is {self.min_route:.1f} m away"
        )

    def _search(self, src, heading):
        cm = self.cm
        if heading is None:
            return dijkstra(cm.cost, src, cm.resolution, self.max_cost)
        k = int(np.ceil(1.5 / cm.resolution))
        r0, c0 = max(src[0] - k, 0), max(src[1] - k, 0)
        r1, c1 = min(src[0] + k + 1, cm.cost.shape[0]), min(src[1] + k + 1, cm.cost.shape[1])
        rows, cols = np.mgrid[r0:r1, c0:c1]
        dr, dc = rows - src[0], cols - src[1]
        behind = (dc * np.cos(heading) + dr * np.sin(heading) < -0.5) & (dr**2 + dc**2 <= k * k)
        saved = cm.cost[r0:r1, c0:c1].copy()
        cm.cost[r0:r1, c0:c1][behind] = np.inf
        try:
            return dijkstra(cm.cost, src, cm.resolution, self.max_cost)
        finally:
            cm.cost[r0:r1, c0:c1] = saved


def _schedule(cfg: RobotConfig, t: np.ndarray, rng: np.random.Generator):
    """Per-tick cruise speed (N,), stop flags (N,) and process noise (N, 2)."""
    duration = t[-1] + 1.0
    n_change = int(duration / cfg.speed_change_interval * 3) + 10
    changes = np.cumsum(rng.exponential(cfg.speed_change_interval, n_change))
    speeds = rng.uniform(*cfg.speed_range, n_change + 1)
    v_target = speeds[np.searchsorted(changes, t)]
    stopped = np.zeros(len(t), dtype=bool)
    if cfg.stop_rate > 0:
        n_stop = int(duration * cfg.stop_rate * 3) + 10
        starts = np.cumsum(rng.exponential(1.0 / cfg.stop_rate, n_stop))
        ends = starts + rng.uniform(*cfg.stop_duration, n_stop)
        marks = np.zeros(len(t) + 1, dtype=np.int64)
        np.add.at(marks, np.searchsorted(t, starts), 1)
        np.add.at(marks, np.searchsorted(t, ends), -1)
        stopped = np.cumsum(marks)[:-1] > 0
    noise = rng.standard_normal((len(t), 2)) * np.asarray(cfg.process_noise)
    return v_target, stopped, noise


def drive(
    m: SemanticMap,
    cfg: RobotConfig,
    sensor: SensorSpec,
    task: TaskSpec,
    n_lidar_frames: int,
    seed: int,
) -> Drive:
    """Drive the robot through ``m`` long enough for ``n_lidar_frames`` lidar frames.

    Lidar frames come every ``sensor.scan_period``, odometry every ``sensor.velocity_period``;
    routes keep ``task.robot_radius`` from ground that ``task.profile`` cannot traverse.

    The robot starts on a random free cell, heading along its first route at cruise speed
    (as if cut from a longer drive). Deterministic for a given seed. Raises MapError when the
    map offers no traversable area for the profile, or none wide enough for the robot.
    """
    if n_lidar_frames < 1:
        raise ValueError(f"n_lidar_frames must be >= 1, got {n_lidar_frames}")
    cfg.check_sensor(sensor)
    m.require_traversable(task.profile)
    rng = np.random.default_rng(seed)
    router = _Router(m, cfg, task, rng)
    dt = 1.0 / cfg.sim_rate
    per_odom = round(cfg.sim_rate * sensor.velocity_period)
    per_lidar = round(cfg.sim_rate * sensor.scan_period)
    k_first = math.ceil(cfg.first_lidar_time * cfg.sim_rate - 1e-9)
    n_ticks = k_first + (n_lidar_frames - 1) * per_lidar + 1
    t = np.arange(n_ticks) * dt
    v_target, stopped, noise = _schedule(cfg, t, rng)

    route = router.first_route()
    ahead_pt = route[min(np.searchsorted(_arc(route), cfg.lookahead), len(route) - 1)]
    yaw0 = math.atan2(ahead_pt[1] - route[0, 1], ahead_pt[0] - route[0, 0])
    poses = np.zeros((n_ticks, 3))
    vel = np.zeros((n_ticks, 2))
    poses[0] = (route[0, 0], route[0, 1], yaw0)
    state = np.array([route[0, 0], route[0, 1], yaw0, v_target[0], 0.0])
    horizon = cfg.lookahead + cfg.speed_range[1] ** 2 / (2 * cfg.max_accel) + 1.0
    stop_at_end, pending = False, route
    vehicle = cfg.vehicle
    limits, follower = vehicle.limits(), vehicle.follower()
    k = 0
    while k < n_ticks - 1:
        k, idx = follow_route(
            route,
            turn_speed_cap(route, _arc(route), cfg.lookahead, cfg.max_yaw_rate),
            stop_at_end,
            horizon,
            k,
            state,
            poses,
            vel,
            v_target,
            stopped,
            noise,
            dt,
            limits,
            follower,
            vehicle.noise_at_rest,
            _GOAL_TOLERANCE,
        )
        if k >= n_ticks - 1:
            break
        if stop_at_end:
            route, stop_at_end = pending, False
            continue
        end = router.cm.frame.world_to_cell(route[-1])
        s = _arc(route)
        back = route[np.searchsorted(s, s[-1] - 1.0)]  # heading over the last metre
        heading = math.atan2(route[-1, 1] - back[1], route[-1, 0] - back[0])
        nxt, ahead = router.route((int(end[0]), int(end[1])), heading)
        if ahead:
            route = np.concatenate([route[idx:], nxt[1:]])
        else:
            route, stop_at_end, pending = route[idx:], True, nxt
    vel[-1] = state[3:5]

    odom_idx = np.arange(0, n_ticks, per_odom)
    odom = vel[odom_idx] + rng.standard_normal((len(odom_idx), 2)) * np.asarray(cfg.odom_noise)
    lidar_idx = k_first + np.arange(n_lidar_frames) * per_lidar
    return Drive(t, poses, t[odom_idx], odom, t[lidar_idx], poses[lidar_idx].copy())


def _densify(pts: np.ndarray, step: float) -> np.ndarray:
    """Polyline (K, 2) resampled to points at most ``step`` apart, keeping both ends."""
    s = _arc(pts)
    q = np.linspace(0.0, s[-1], max(int(np.ceil(s[-1] / step)), 1) + 1)
    return point_at(pts, s, q)


def _arc(pts: np.ndarray) -> np.ndarray:
    """Cumulative arc length (K,) [m] of a polyline (K, 2)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _goes_ahead(route: np.ndarray, heading: float, dist: float) -> bool:
    """True if every route point within ``dist`` m (arc) lies within 100 deg of ``heading``."""
    s = _arc(route)
    rel = route[(s <= dist) & (s > 0.5)] - route[0]
    if len(rel) == 0:
        return True
    dev = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - heading)))
    return bool(np.all(np.abs(dev) <= np.radians(100.0)))
