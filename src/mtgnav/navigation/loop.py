"""The closed loop: a simulated robot drives to a goal with a ``Navigator`` and a local follower.

This module is the simulator side only: body, sensors, people, and the referee. Every
``1 / sim_rate`` s the robot (``navigation.robot``) moves; odometry (executed velocity plus
noise) goes to the navigator every ``sensor.velocity_period``, a lidar scan of the scene with
the pedestrians where they are at that instant every ``sensor.scan_period``. On every tick the
navigator (``planning.navigator``: replanning, critics, memory, recovery, yielding, all its
rules documented there) is asked what to do with the pose the robot believes (the true pose,
or a ``localisation`` model's estimate) and the goal's map-frame position; it never sees the
map. The driver follows its command: pure pursuit along the path (under its speed cap), a turn
in place to its heading (stopping first), or standing still.

**The run ends** when the robot is within the navigator's ``goal_radius`` of the goal
("reached"), when its disc (the task's robot radius) touches a solid obstacle ("collision") or
a pedestrian by its own fault ("pedestrian"), when it has driven ``max_nt_distance`` metres on
ground its profile may not cross ("off_route"), when it leaves the map ("left_map"), when the
navigator gives up ("stuck"), or at the time limit, ``max(min_timeout, timeout_factor x
shortest traversable path / max_speed)`` ("timeout"). Planning takes no simulated time.

**Pedestrian contacts** are judged once each, at first contact (``Contacts``): the robot's
fault only when it moves towards the person, faster than they close in on it (people walk
their routes blind to the robot). Contacts while the robot stands (``contacts_standing``) or
that it did not cause are counted and do not end the run.

**Revisited share**: the share of the distance driven over ground (cells of ``revisit_cell``
metres) the robot had left, after driving at least ``revisit_gap`` metres elsewhere, and came
back to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from tqdm import tqdm

from mtgnav.config import ConfigError
from mtgnav.generators.privileged import Privileged
from mtgnav.navigation.robot import MotionConfig, Pursuit, pursuit_command, step, turn_command
from mtgnav.navigation.world import NavigationError, NavWorld
from mtgnav.planning import Planner
from mtgnav.planning.navigator import NavCommand, Navigator, NavigatorConfig, Route
from mtgnav.world.classes import CLASS_NAMES, traversable_lut
from mtgnav.world.people import Crowd

OUTCOMES = ("reached", "collision", "pedestrian", "off_route", "left_map", "stuck", "timeout")
NT_CLASSES = ("road", "grass", "curb", "other")  # how non-traversable distance is broken down


class Localisation(Protocol):
    """What the robot believes its pose is: ``update`` on every odometry tick."""

    def reset(self, seed: int) -> None: ...

    def update(
        self, t: float, true_pose: np.ndarray, v_meas: float, w_meas: float
    ) -> np.ndarray: ...


@dataclass
class NavConfig:
    """The closed loop's settings (SI units: m, s); the navigator's rules are ``navigator``."""

    motion: MotionConfig = field(default_factory=MotionConfig)
    navigator: NavigatorConfig = field(default_factory=NavigatorConfig)
    sim_rate: float = 30.0  # [Hz], a multiple of the sensor's lidar and odometry rates
    max_nt_distance: float = 20.0
    timeout_factor: float = 3.0
    min_timeout: float = 60.0
    revisit_cell: float = 2.5
    revisit_gap: float = 10.0

    def __post_init__(self) -> None:
        positive = ("sim_rate", "max_nt_distance", "timeout_factor", "revisit_cell")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"NavConfig.{name} must be > 0, got {value!r}")
        for name in ("min_timeout", "revisit_gap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"NavConfig.{name} must be >= 0, got {value!r}")

    def ticks(self, period: float, what: str) -> int:
        """Simulation ticks per ``period`` [s]; ConfigError unless it is a whole number."""
        n = self.sim_rate * period
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ConfigError(
                f"NavConfig.sim_rate {self.sim_rate:g} Hz must be a whole multiple of the "
                f"sensor's {what} rate ({1 / period:g} Hz)"
            )
        return round(n)


@dataclass
class PlanRecord:
    """One planning call: when, from where, what came back and how long it took.

    Attributes:
        t: simulation time [s]; pose: (3,) true map-frame pose.
        trajectories: (K, T, 2) float32 robot frame; chosen: index or None.
        blocked: (K,) bool, vetoed by a hard critic (clearance); status: the plan's status as
            the navigator judged it; committed: no goal behind (a route taken after a turn to
            the goal or out of a dead end).
        latency_ms: wall time of ``Planner.plan`` (with the oracle's ground truth) [ms];
            command: the navigator's status after it; stages_ms: the plan's wall time per
            stage (``Plan.timings_ms``: binning, history, model, safety, choice) [ms].
    """

    t: float
    pose: np.ndarray
    trajectories: np.ndarray
    chosen: int | None
    blocked: np.ndarray
    status: str
    committed: bool
    latency_ms: float
    command: str = ""
    stages_ms: dict[str, float] = field(default_factory=dict)


@dataclass
class ScanRecord:
    """A scan kept for the recordings: time [s], true pose (3,), returns (N, 4) float32 x, y, z
    [m] in the sensor frame and intensity, and pedestrians (P, 3) x, y, radius [m], map frame."""

    t: float
    pose: np.ndarray
    points: np.ndarray
    people: np.ndarray


class RunListener(Protocol):
    """What sees a run as it happens (e.g. ``foxglove.LiveView``): every true pose (3,) at
    its time [s], starting with the start pose, every scan and every plan."""

    def on_pose(self, t: float, pose: np.ndarray) -> None: ...

    def on_scan(self, scan: ScanRecord) -> None: ...

    def on_plan(self, plan: PlanRecord) -> None: ...


@dataclass
class NavRun:
    """What happened in one run.

    Attributes:
        outcome: one of OUTCOMES; success: outcome == "reached".
        time: simulated duration [s]; distance: driven [m].
        nt_distance: driven on ground the profile may not cross, per NT_CLASSES [m].
        shortest: shortest traversable path length start -> goal [m]; timeout [s].
        final_distance: straight-line distance to the goal at the end [m].
        times: (N,) [s] and poses: (N, 3) true poses at every tick.
        plans: every planning call; scans: kept scans (with ``record``), else empty.
        revisited: distance driven over ground already visited [m] (module docstring).
        contacts_standing: pedestrian contacts while the robot stood; contacts_other: those
            it did not cause while moving.
        statuses: ticks per navigator status.
    """

    outcome: str
    time: float
    distance: float
    nt_distance: dict[str, float]
    shortest: float
    timeout: float
    final_distance: float
    times: np.ndarray
    poses: np.ndarray
    plans: list[PlanRecord]
    scans: list[ScanRecord]
    revisited: float = 0.0
    contacts_standing: int = 0
    contacts_other: int = 0
    statuses: dict[str, int] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == "reached"

    @property
    def revisited_share(self) -> float:
        """Share of the distance driven over ground already visited (0 without driving)."""
        return self.revisited / self.distance if self.distance > 0 else 0.0


class Contacts:
    """Pedestrian contacts of one run, each judged once at first contact (module docstring)."""

    def __init__(self, crowd: Crowd, robot_radius: float) -> None:
        self.crowd, self.radius = crowd, robot_radius
        self.touching = np.zeros(len(crowd), bool)
        self.standing = 0
        self.other = 0

    def fault(self, t: float, pose: np.ndarray, v: float) -> bool:
        """Whether a contact that begins at time ``t`` [s] with the robot at ``pose`` (3,)
        moving at ``v`` [m/s] is the robot's fault (new contacts counted either way)."""
        if not len(self.crowd):
            return False
        now = self.crowd.positions(t)
        rel = now - pose[:2]
        d = np.hypot(rel[:, 0], rel[:, 1])
        hit = d <= self.radius + self.crowd.radius
        new = hit & ~self.touching
        self.touching = hit
        if not new.any():
            return False
        if v <= 0.05:
            self.standing += int(new.sum())
            return False
        u = rel[new] / np.maximum(d[new], 1e-9)[:, None]
        robot_in = v * (u @ np.array([math.cos(pose[2]), math.sin(pose[2])]))
        walk = (now[new] - self.crowd.positions(t - 0.1)[new]) / 0.1
        theirs = -(walk * u).sum(axis=1)  # their speed towards the robot
        fault = (robot_in > 0.05) & (robot_in > theirs)
        self.other += int((~fault).sum())
        return bool(fault.any())


class Revisits:
    """Distance driven over ground already visited (``NavConfig.revisit_cell`` / ``_gap``)."""

    def __init__(self, cell: float, gap: float) -> None:
        self.cell, self.gap = cell, gap
        self.last_seen: dict[tuple[int, int], float] = {}
        self.here: tuple[int, int] | None = None
        self.again = False
        self.total = 0.0

    def add(self, xy: np.ndarray, odometer: float, moved: float) -> None:
        """The robot reached ``xy`` (2,) having driven ``odometer`` [m], ``moved`` this tick."""
        key = (int(math.floor(xy[0] / self.cell)), int(math.floor(xy[1] / self.cell)))
        if key != self.here:
            seen = self.last_seen.get(key)
            self.again = seen is not None and odometer - seen > self.gap
            self.here = key
        if self.again:
            self.total += moved
        self.last_seen[key] = odometer


def nt_class(c: int) -> str:
    """The NT_CLASSES bucket of map class ``c``."""
    name = CLASS_NAMES[c]
    return name if name in NT_CLASSES else "other"


def drive_command(
    cmd: NavCommand, state: np.ndarray, pursuit: Pursuit | None, motion: MotionConfig
) -> tuple[float, float]:
    """(v, w) the driver commands for a navigator command from ``state`` (5,) (as the robot
    believes it): pursuit along the path under its speed cap, a turn in place after stopping,
    else standing."""
    if cmd.status in ("driving", "yielding") and len(cmd.path) >= 2 and pursuit is not None:
        if cmd.max_speed is not None and cmd.max_speed <= 0:
            return 0.0, 0.0
        v, w, _ = pursuit_command(pursuit, state, motion)
        if cmd.max_speed is not None and v > cmd.max_speed:
            w, v = w * cmd.max_speed / v, cmd.max_speed
        return v, w
    if cmd.heading is not None:
        if state[3] > 0.05:  # stop first, then turn on the spot
            return 0.0, 0.0
        return turn_command(state, cmd.heading, motion)
    return 0.0, 0.0


def navigate(
    world: NavWorld,
    planner: Planner | Navigator,
    start: tuple[float, float, float],
    goal: tuple[float, float],
    cfg: NavConfig | None = None,
    seed: int = 0,
    *,
    shortest: float | None = None,
    record: bool = False,
    progress: bool = False,
    crowd: Crowd | None = None,
    route: Route | None = None,
    localisation: Localisation | None = None,
    listener: RunListener | None = None,
) -> NavRun:
    """Drive from ``start`` = (x, y, yaw) to ``goal`` = (x, y) (map frame).

    ``planner``: a ``Planner`` (wrapped in a ``Navigator`` with ``cfg.navigator``) or a
    ``Navigator``; either is reset first (with ``route`` as its route), so one loaded planner
    drives run after run.
    ``seed`` draws the pedestrians, the lidar noise and the motion and odometry noise, so a run
    repeats exactly for a seed (and every planner given the same seed meets the same people).
    ``shortest`` (the traversable path length, computed when None) sets the time limit.
    ``record`` keeps every scan (returns and nearby pedestrians) for the GIF and MCAP.
    ``crowd`` replaces the seed's pedestrians (a scripted scene). ``route``: a coarse route for
    the navigator (``Route``). ``localisation``: the pose the robot believes (reset with
    ``seed``, updated on every odometry tick); None: the true pose. ``listener`` sees every
    pose, scan and plan as it happens (``RunListener``).
    """
    cfg = cfg or NavConfig()
    nav = planner if isinstance(planner, Navigator) else Navigator(planner, cfg.navigator)
    nav.reset(route)
    planner = nav.planner
    settings = world.settings
    sensor, task = settings.sensor, settings.task
    if not planner.sensor.geometry().same_as(sensor.geometry()):
        raise NavigationError(
            f"planner {planner.generator.name!r} reads a {planner.sensor.geometry().shape} beam "
            f"layout; this world's lidar has {sensor.geometry().shape} (give the planner the "
            "world's sensor spec, or a world sensed like its training data)"
        )
    per_lidar = cfg.ticks(sensor.scan_period, "lidar")
    per_odom = cfg.ticks(sensor.velocity_period, "odometry")
    start_a = np.asarray(start, dtype=np.float64)
    goal_a = np.asarray(goal, dtype=np.float64)
    if shortest is None:
        shortest = world.shortest_length(start_a[:2], goal_a)
    timeout = max(cfg.min_timeout, cfg.timeout_factor * shortest / cfg.motion.max_speed)
    seeds = np.random.SeedSequence(seed).spawn(3)
    if crowd is None:
        crowd = world.crowd(int(seeds[0].generate_state(1)[0]))
    lidar_rng, noise_rng = np.random.default_rng(seeds[1]), np.random.default_rng(seeds[2])
    if localisation is not None:
        localisation.reset(seed)
    lidar = world.lidar()
    trav = traversable_lut(task.profile)
    dt = 1.0 / cfg.sim_rate
    process = np.asarray(cfg.motion.process_noise)
    odom_std = np.asarray(cfg.motion.odom_noise)
    privileged = planner.generator if isinstance(planner.generator, Privileged) else None
    contacts = Contacts(crowd, task.robot_radius)
    revisits = Revisits(cfg.revisit_cell, cfg.revisit_gap)

    state = np.array([*start_a, 0.0, 0.0])
    believed = state[:3].copy()
    executed = (0.0, 0.0)
    nt = dict.fromkeys(NT_CLASSES, 0.0)
    distance = 0.0
    times, poses, scans, plans = [0.0], [state[:3].copy()], [], []
    statuses: dict[str, int] = {}
    pursuit, path_id = None, -1
    outcome = None
    bar = tqdm(total=round(timeout), desc="simulated s", unit="s", disable=not progress)
    if listener is not None:
        listener.on_pose(0.0, poses[0])
    k = 0
    while outcome is None:
        t = k * dt
        pose = state[:3].copy()
        if k % per_odom == 0:
            meas = np.asarray(executed) + noise_rng.standard_normal(2) * odom_std
            nav.add_odometry(float(meas[0]), float(meas[1]), t)
            if localisation is not None:
                believed = np.asarray(
                    localisation.update(t, pose, float(meas[0]), float(meas[1])), dtype=np.float64
                )
        if localisation is None:
            believed = pose
        if k % per_lidar == 0:
            people = crowd.cylinders(t)
            scan = lidar.scan(world.scene, pose, people, lidar_rng, stamp=t)
            nav.add_scan(scan, t)
            if privileged is not None:
                privileged.observe(pose, goal_a)
            if record or listener is not None:
                near = people[np.hypot(*(people[:, :2] - pose[:2]).T) < 40.0][:, :3]
                kept = ScanRecord(t, pose, _scan_points(scan), near)
                if record:
                    scans.append(kept)
                if listener is not None:
                    listener.on_scan(kept)
        cmd = nav.step(believed, t, goal_a)
        statuses[cmd.status] = statuses.get(cmd.status, 0) + 1
        if cmd.plan is not None:
            plans.append(
                PlanRecord(t, pose.copy(), cmd.plan.trajectories, cmd.chosen, cmd.vetoed,
                           cmd.plan_status, cmd.committed, cmd.plan_ms, cmd.status,
                           dict(cmd.plan.timings_ms))
            )  # fmt: skip
            if listener is not None:
                listener.on_plan(plans[-1])
        if cmd.status == "stuck":
            outcome = "stuck"
            break
        if cmd.path_id != path_id and len(cmd.path) >= 2:
            pursuit, path_id = Pursuit.along(cmd.path), cmd.path_id
        v_cmd, w_cmd = drive_command(cmd, np.array([*believed, *state[3:]]), pursuit, cfg.motion)
        state, ve, we = step(
            state, v_cmd, w_cmd, cfg.motion, dt, noise_rng.standard_normal(2) * process
        )
        executed = (ve, we)
        k += 1
        t = k * dt
        moved = ve * dt
        distance += moved
        xy = state[:2]
        revisits.add(xy, distance, moved)
        times.append(t)
        poses.append(state[:3].copy())
        if listener is not None:
            listener.on_pose(t, poses[-1])
        if k % round(cfg.sim_rate) == 0:
            bar.update()
        c = int(world.map.lookup(xy))
        if not trav[c]:
            nt[nt_class(c)] += moved
        outcome = run_outcome(world, contacts, state[:3], goal_a, t, ve, nt, timeout, cfg)
    bar.close()
    return NavRun(
        outcome=outcome,
        time=t,
        distance=distance,
        nt_distance=nt,
        shortest=float(shortest),
        timeout=timeout,
        final_distance=float(np.hypot(*(state[:2] - goal_a))),
        times=np.array(times),
        poses=np.array(poses),
        plans=plans,
        scans=scans,
        revisited=revisits.total,
        contacts_standing=contacts.standing,
        contacts_other=contacts.other,
        statuses=statuses,
    )


def run_outcome(
    world: NavWorld,
    contacts: Contacts,
    pose: np.ndarray,
    goal: np.ndarray,
    t: float,
    v: float,
    nt: dict[str, float],
    timeout: float,
    cfg: NavConfig,
) -> str | None:
    """The outcome that ends a run with the robot at map-frame ``pose`` (3,) moving at ``v``
    [m/s] at time ``t`` [s] having driven ``nt`` [m] on non-traversable ground, or None (checked
    in the order of the module docstring: reaching the goal first)."""
    task = world.settings.task
    xy = pose[:2]
    if math.hypot(xy[0] - goal[0], xy[1] - goal[1]) <= cfg.navigator.goal_radius:
        return "reached"
    if not world.map.frame.contains(world.map.frame.world_to_cell(xy)):
        return "left_map"
    if float(world.solid_distance(xy)) < task.robot_radius:
        return "collision"
    if contacts.fault(t, pose, v):
        return "pedestrian"
    if sum(nt.values()) >= cfg.max_nt_distance:
        return "off_route"
    if t >= timeout:
        return "timeout"
    return None


def _scan_points(scan) -> np.ndarray:
    """(N, 4) float32 x, y, z [m] in the sensor frame and intensity of a scan's returns."""
    return scan.points()[:, :4].astype(np.float32)
