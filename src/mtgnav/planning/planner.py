"""``Planner``: any trajectory generator behind one call a robot makes, with checked paths.

``plan(obs_or_history, goal)`` runs the generator on an observation (given, or assembled from
the streaming history), checks every path against the obstacles visible in the scans
(``planning.safety``), and, given a goal in the robot frame, chooses a path by the paper's rule
(appendix "Real-world Experiment"): among the *clear* paths, the one whose last waypoint is
nearest the goal; paths within ``tie_margin`` of the nearest are near ties, broken by the
highest confidence. ``Plan.status`` says what happened; a path is chosen only with "ok":

- "goal_reached": the goal lies within ``goal_tolerance`` of the robot;
- "no_clear_path": every path is blocked by a visible obstacle;
- "no_goal": no goal was given (paths are checked, none chosen);
- "goal_behind": the goal's bearing is beyond +-``behind_deg`` (the paths cover the field of
  view ahead; turn towards the goal first);
- "ok": ``chosen`` and ``next_waypoint`` are set.

Learned models load lazily (torch only with ``backend="torch"``); ``backend="onnx"`` runs an
exported model with ONNX Runtime (``planning.onnx_backend``) without importing torch.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mtgnav.config import ConfigError
from mtgnav.errors import MtgnavError
from mtgnav.generators.api import (
    FrameGenerator,
    TrajectoryGenerator,
    TraversabilityGrid,
    make_generator,
)
from mtgnav.generators.registry import shipped_names
from mtgnav.planning.critics import Critic, PathContext, choose, evaluate, paper_critics
from mtgnav.planning.history import HistoryConfig, ScanHistory, Sensed, sensed_from_clouds
from mtgnav.planning.refine import RefineConfig, offwalk_share, refine_paths
from mtgnav.planning.safety import SafetyCheck, SafetyConfig, truncate_paths
from mtgnav.sensors.pointcloud import CloudConfig
from mtgnav.sensors.scan import Observation, ObservationError, describe
from mtgnav.spec import SensorSpec, TaskSpec

STATUSES = ("ok", "no_goal", "no_clear_path", "goal_behind", "goal_reached")
BACKENDS = ("torch", "onnx")
SHIPPED = shipped_names()


class PlanningError(MtgnavError, ValueError):
    """A planner that cannot be built or a request it cannot answer."""


@dataclass(frozen=True)
class PlannerConfig:
    """How plans are checked and chosen (lengths [m], angles [deg])."""

    safety: SafetyConfig = field(default_factory=SafetyConfig)
    cloud: CloudConfig = field(default_factory=CloudConfig)
    history: HistoryConfig = field(default_factory=HistoryConfig)
    # Paths refined on the generator's predicted grid (planning.refine), when it predicts one.
    refine: RefineConfig = field(default_factory=RefineConfig)
    truncate_blocked: bool = False  # cut blocked paths at their clear length
    tie_margin: float = 0.5  # last-waypoint distances this close to the nearest are near ties
    behind_deg: float = 90.0  # a goal bearing beyond this is behind the robot
    goal_tolerance: float = 0.5  # a goal this close is reached
    lookahead: float = 0.5  # next waypoint: the chosen path's first one at least this far away

    def __post_init__(self) -> None:
        for name in ("tie_margin", "goal_tolerance", "lookahead"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"PlannerConfig.{name} must be finite and >= 0, got {value!r}")
        if not 0 < self.behind_deg <= 180:
            raise ConfigError(
                f"PlannerConfig.behind_deg must lie in (0, 180], got {self.behind_deg}"
            )


@dataclass
class Plan:
    """One planning step's answer; every array is finite.

    Attributes:
        trajectories: (K, T, 2) float32 waypoints [m], robot frame (x forward, y left), origin
            excluded; blocked paths cut at their clear length with ``truncate_blocked``.
        raw_trajectories: (K, T, 2) float32 as the generator returned them, refined on its
            predicted grid when it has one and ``PlannerConfig.refine.enabled``.
        unrefined: (K, T, 2) float32 the generator's paths before refinement (None: none done).
        confidence: (K,) float32 in the generator's scale (higher = more confident), or None
            for generators without one.
        clear_length: (K,) float64 [m] along each path before the robot's disc meets a visible
            obstacle (= path_length when none).
        path_length: (K,) float64 [m] from the robot through the waypoints.
        blocked: (K,) bool, clear_length < path_length.
        offwalk: (K,) float64 predicted share of each path's length off the walkway (on cells
            the generator's grid predicts non-traversable), or None without a predicted grid.
        traversability: the generator's predicted grid, or None.
        status: one of STATUSES (module docstring).
        chosen: index of the chosen path (only with status "ok").
        next_waypoint: (2,) [m] for a local follower (only with status "ok").
        goal: (2,) [m] robot frame, or None.
        warnings: ``name: detail`` notes about the input (intensity_missing, few_returns, ...).
        low_confidence: the scans had too few returns to trust the paths.
        generator: the generator's name.
        stamp: time of the newest scan [s], when known.
        timings_ms: wall time [ms] of the stages: "binning" (the clouds of this plan: the
            newest scan's, binned when it arrived, in streaming; all of them in
            ``plan_clouds``; 0 for an observation), "history" (the observation assembled and
            checked), "model", "refine" (refinement and off-walkway shares), "safety"
            (obstacles and path check), "choice", and "total"
            (binning plus the whole ``plan`` call).
        cpu_ms: the same stages in process CPU time [ms].
    """

    trajectories: np.ndarray
    raw_trajectories: np.ndarray
    confidence: np.ndarray | None
    clear_length: np.ndarray
    path_length: np.ndarray
    blocked: np.ndarray
    status: str
    chosen: int | None
    next_waypoint: np.ndarray | None
    goal: np.ndarray | None
    warnings: tuple[str, ...]
    low_confidence: bool
    generator: str
    stamp: float | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    cpu_ms: dict[str, float] = field(default_factory=dict)
    offwalk: np.ndarray | None = None
    traversability: TraversabilityGrid | None = None
    unrefined: np.ndarray | None = None

    @property
    def chosen_path(self) -> np.ndarray | None:
        """(T, 2) waypoints of the chosen path, or None."""
        return None if self.chosen is None else self.trajectories[self.chosen]

    def to_json(self) -> dict[str, Any]:
        """A strict-JSON dict (no NaN): status, choice, input notes and every path."""

        def pt(a: np.ndarray | None) -> list[float] | None:
            return None if a is None else [round(float(x), 4) for x in a]

        paths = []
        for k in range(len(self.trajectories)):
            paths.append(
                {
                    "waypoints": [pt(p) for p in self.trajectories[k]],
                    "confidence": None
                    if self.confidence is None
                    else round(float(self.confidence[k]), 5),
                    "clear_length_m": round(float(self.clear_length[k]), 3),
                    "path_length_m": round(float(self.path_length[k]), 3),
                    "blocked": bool(self.blocked[k]),
                    "offwalk": None if self.offwalk is None else round(float(self.offwalk[k]), 4),
                }
            )
        return {
            "frame": "robot: x forward, y left [m], origin at the robot, excluded from waypoints",
            "generator": self.generator,
            "status": self.status,
            "chosen": self.chosen,
            "next_waypoint": pt(self.next_waypoint),
            "goal": pt(self.goal),
            "stamp": self.stamp,
            "low_confidence": self.low_confidence,
            "warnings": list(self.warnings),
            "truncated": bool(not np.array_equal(self.trajectories, self.raw_trajectories)),
            "refined": self.unrefined is not None,
            "timings_ms": {k: round(float(v), 4) for k, v in self.timings_ms.items()},
            "cpu_ms": {k: round(float(v), 4) for k, v in self.cpu_ms.items()},
            "paths": paths,
        }


class _StageClock:
    """Wall and CPU time [ms] of consecutive stages of one plan."""

    def __init__(self, binning: tuple[float, float]) -> None:
        self.wall: dict[str, float] = {"binning": binning[0]}
        self.cpu: dict[str, float] = {"binning": binning[1]}
        self.start = self.last = (time.perf_counter(), time.process_time())

    def lap(self, stage: str) -> None:
        now = (time.perf_counter(), time.process_time())
        self.wall[stage] = 1e3 * (now[0] - self.last[0])
        self.cpu[stage] = 1e3 * (now[1] - self.last[1])
        self.last = now

    def totals(self) -> tuple[dict[str, float], dict[str, float]]:
        """(wall, cpu) stage dicts, with "total": binning plus the whole call."""
        self.wall["total"] = self.wall["binning"] + 1e3 * (self.last[0] - self.start[0])
        self.cpu["total"] = self.cpu["binning"] + 1e3 * (self.last[1] - self.start[1])
        return self.wall, self.cpu


def judge_paths(
    ctx: PathContext, critics: list[Critic], cfg: PlannerConfig, goal: np.ndarray | None
) -> tuple[str, int | None, np.ndarray, np.ndarray]:
    """The critics' manager: (status, chosen index, costs (K,), hard-vetoed (K,)).

    ``goal`` (2,) robot frame decides "goal_reached" / "no_goal"; ``ctx.target`` (the goal, or
    a route point or frontier the robot steers at) decides "goal_behind" and is what the
    progress critic aims at. Statuses in the order of the module docstring; then
    ``critics.choose``: the cheapest allowed path, near ties broken by confidence.
    """
    k = len(ctx.trajectories)
    if goal is not None and math.hypot(*goal) <= cfg.goal_tolerance:
        return "goal_reached", None, np.zeros(k), np.zeros(k, bool)
    cost, hard = evaluate(critics, ctx)
    if np.all(hard):
        return "no_clear_path", None, cost, hard
    target = ctx.target
    if goal is None or target is None:
        return "no_goal", None, cost, hard
    if abs(math.degrees(math.atan2(target[1], target[0]))) > cfg.behind_deg:
        return "goal_behind", None, cost, hard
    chosen, cost, hard = choose(critics, ctx, cfg.tie_margin)
    if chosen is None:
        return "no_clear_path", None, cost, hard
    return "ok", chosen, cost, hard


def choose_path(
    trajectories: np.ndarray,
    confidence: np.ndarray | None,
    blocked: np.ndarray,
    goal: np.ndarray | None,
    cfg: PlannerConfig,
) -> tuple[str, int | None]:
    """(status, chosen index) by the paper's rule (module docstring): the manager
    ``judge_paths`` with the clearance and progress critics on the ``blocked`` flags.

    trajectories (K, T, 2), confidence (K,) or None, blocked (K,), goal (2,) or None.
    """
    length = np.ones(len(trajectories))
    ctx = PathContext(
        trajectories=np.asarray(trajectories, dtype=np.float64),
        clear_length=np.where(blocked, 0.0, length),
        path_length=length,
        target=goal,
        confidence=confidence,
    )
    status, chosen, _, _ = judge_paths(ctx, paper_critics(), cfg, goal)
    return status, chosen


def next_waypoint(path: np.ndarray, lookahead: float) -> np.ndarray:
    """The first waypoint of ``path`` (T, 2) at least ``lookahead`` [m] from the robot (the
    last one when none is)."""
    far = np.flatnonzero(np.hypot(path[:, 0], path[:, 1]) >= lookahead)
    return np.asarray(path[far[0] if len(far) else -1], dtype=np.float64)


def _goal(goal) -> np.ndarray:
    """A goal (x, y) [m] as (2,) float64; PlanningError for anything but two finite numbers."""
    try:
        arr = np.asarray(goal) if isinstance(goal, list | tuple | np.ndarray) else None
    except ValueError:  # a ragged list
        arr = None
    if arr is None or arr.dtype.kind not in "iuf" or arr.size != 2:
        raise PlanningError(
            f"goal must be (x, y): two numbers [m] in the robot frame, got {describe(goal)}"
        )
    xy = arr.astype(np.float64).reshape(2)
    if not np.all(np.isfinite(xy)):
        raise PlanningError(f"goal must be finite, got {goal!r}")
    return xy


def _load(
    name_or_path: str | os.PathLike,
    backend: str,
    task: TaskSpec | None,
    sensor: SensorSpec | None,
) -> TrajectoryGenerator:
    if backend not in BACKENDS:
        raise PlanningError(f"unknown backend {backend!r}; choose one of {list(BACKENDS)}")
    if backend == "onnx":
        from mtgnav.planning.onnx_backend import OnnxGenerator

        if not os.path.isfile(name_or_path):
            raise PlanningError(
                f"backend 'onnx' needs an exported model file; {os.fspath(name_or_path)!r} is "
                "not one (make it with `mtgnav export --generator NAME --out FILE.onnx`)"
            )
        return OnnxGenerator(name_or_path)
    return make_generator(os.fspath(name_or_path), task=task, sensor=sensor)


class Planner:
    """A generator, the sensor and task specs it runs with, a streaming history.

    The specs come from ``sensor`` / ``task`` when given (a peer is built for them, a learned
    model trained for others is refused naming the fields), else from the generator (learned
    models and ONNX files carry theirs), else the spec defaults.
    """

    def __init__(
        self,
        generator: str | os.PathLike | TrajectoryGenerator,
        *,
        backend: str = "torch",
        sensor: SensorSpec | None = None,
        task: TaskSpec | None = None,
        config: PlannerConfig | None = None,
    ) -> None:
        if isinstance(generator, str | os.PathLike):
            generator = _load(generator, backend, task, sensor)
        if isinstance(generator, FrameGenerator) and not isinstance(generator, TrajectoryGenerator):
            raise PlanningError(
                f"generator {generator.name!r} reads the evaluation frame (ground truth); a "
                "planner has only the observation"
            )
        if not isinstance(generator, TrajectoryGenerator):
            raise PlanningError(f"{generator!r} has no name and generate(observation)")
        self.generator = generator
        self.sensor = sensor or getattr(generator, "sensor", None) or SensorSpec()
        self.task = task or getattr(generator, "task", None) or TaskSpec()
        self.config = config or PlannerConfig()
        geometry = getattr(generator, "geometry", None)
        if geometry is not None and not geometry.same_as(self.sensor.geometry()):
            raise PlanningError(
                f"generator {generator.name!r} reads a {geometry.shape} beam layout, the sensor "
                f"spec gives {self.sensor.geometry().shape} (or other beam directions)"
            )
        self.history = ScanHistory(self.sensor, self.config.history, self.config.cloud)
        self._geometry = self.history.geometry  # the observations' own: same_as is quick
        self._safety = SafetyCheck(self.sensor, self.config.safety)

    @classmethod
    def from_pretrained(cls, name: str, *, backend: str = "torch", **kwargs) -> Planner:
        """A planner around shipped weights (``SHIPPED``: "mtg", "mtg1", "dlow", "cvae").

        With ``backend="onnx"`` the weights are exported once (in a child process, so this one
        never imports torch) and cached; see ``onnx_backend.pretrained_onnx``.
        """
        if name not in SHIPPED:
            raise PlanningError(f"no shipped weights named {name!r}; shipped: {list(SHIPPED)}")
        if backend == "onnx":
            from mtgnav.planning.onnx_backend import pretrained_onnx

            return cls(pretrained_onnx(name), backend="onnx", **kwargs)
        return cls(name, backend=backend, **kwargs)

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike, **kwargs) -> Planner:
        """A planner around a checkpoint folder (``runs/<run>/checkpoints/best``)."""
        if not os.path.isdir(path):
            raise PlanningError(f"{os.fspath(path)}: no checkpoint folder there")
        return cls(path, backend="torch", **kwargs)

    def reset(self) -> None:
        """Empty the streaming history and restart the generator's random stream (when it has
        a ``reset``): one loaded planner drives run after run as a fresh one would."""
        self.history.clear()
        reset = getattr(self.generator, "reset", None)
        if callable(reset):
            reset()

    # Streaming.
    def add_scan(self, cloud, stamp: float) -> None:
        """Add a sweep (a point cloud as ``cloud_to_scan`` takes it, or a ``Scan``) at ``stamp``."""
        self.history.add_scan(cloud, stamp)

    def add_odometry(self, v: float, w: float, stamp: float) -> None:
        """Add a velocity reading (v [m/s], w [rad/s]) at ``stamp`` [s]."""
        self.history.add_odometry(v, w, stamp)

    def observation(self, now: float | None = None) -> Observation:
        """The observation ``plan()`` would use now; raises HistoryError when there is none."""
        return self.history.sensed(now).observation

    # Planning.
    def _sensed(self, source, now: float | None) -> Sensed:
        if source is None:
            return self.history.sensed(now)
        if isinstance(source, ScanHistory):
            return source.sensed(now)
        if isinstance(source, Sensed):
            return source
        if isinstance(source, Observation):
            return Sensed(source)
        raise PlanningError(
            f"plan() takes an Observation, a ScanHistory or None, got {type(source).__name__}"
        )

    def plan(self, obs_or_history=None, goal=None, now: float | None = None) -> Plan:
        """Generate, check and choose; see the module docstring.

        ``obs_or_history``: an ``Observation``, a ``ScanHistory``, or None for this planner's
        own history (``now`` [s] judges its staleness). ``goal``: (x, y) [m] robot frame.
        """
        clock = _StageClock((0.0, 0.0))
        sensed = self._sensed(obs_or_history, now)
        clock.wall["binning"], clock.cpu["binning"] = sensed.binning_ms
        obs = sensed.observation
        if not obs.geometry.same_as(self._geometry):
            raise ObservationError(
                f"the observation's beam layout {obs.geometry.shape} differs from the sensor "
                f"spec's {self._geometry.shape} (or its beam directions do)"
            )
        if obs_or_history is not None:  # this planner's own history checked it as it made it
            obs.validate(self.sensor.n_scans, self.sensor.n_velocities)
        goal_xy = None if goal is None else _goal(goal)
        clock.lap("history")
        out = self.generator.generate(obs)
        raw, unrefined, offwalk = out.trajectories, None, None
        clock.lap("model")
        head = out.traversability
        if head is not None:
            if self.config.refine.enabled:
                unrefined = raw
                raw = refine_paths(raw, head.sdf, head.frame, self.config.refine)
            offwalk = offwalk_share(raw, head)
        clock.lap("refine")
        self._safety.obstacles(obs)
        clear, length = self._safety.clearance(raw, self.task.robot_radius)
        blocked = clear < length - 1e-9
        clock.lap("safety")
        trajs = truncate_paths(raw, clear) if self.config.truncate_blocked else raw.copy()
        ctx = PathContext(
            raw, clear, length, target=goal_xy, confidence=out.confidence, offwalk=offwalk
        )
        status, chosen, _, _ = judge_paths(ctx, paper_critics(), self.config, goal_xy)
        nxt = None if chosen is None else next_waypoint(trajs[chosen], self.config.lookahead)
        clock.lap("choice")
        wall_ms, cpu_ms = clock.totals()
        return Plan(
            trajectories=trajs,
            raw_trajectories=raw,
            confidence=out.confidence,
            clear_length=clear,
            path_length=length,
            blocked=blocked,
            status=status,
            chosen=chosen,
            next_waypoint=nxt,
            goal=goal_xy,
            warnings=sensed.warnings,
            low_confidence=sensed.low_returns,
            generator=self.generator.name,
            stamp=sensed.stamp,
            timings_ms=wall_ms,
            cpu_ms=cpu_ms,
            offwalk=offwalk,
            traversability=head,
            unrefined=unrefined,
        )

    def plan_clouds(self, clouds: list, velocity=(0.0, 0.0), goal=None) -> Plan:
        """Plan from 1 .. n_scans point clouds, oldest first (``sensed_from_clouds``)."""
        return self.plan(sensed_from_clouds(clouds, self.sensor, velocity, self.config.cloud), goal)
