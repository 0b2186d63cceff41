"""Judging the K paths of a plan as an ordered list of small critics (as Nav2's controllers do).

Every critic scores all paths at once: (K,) costs in metres-equivalent (lower is better), times
its ``weight``, and may *veto* paths (cost ``inf``). A veto is *hard* (the path is never taken:
blocked by a visible obstacle) or *soft* (the path is passed over while another allowed path
remains: one leading into a remembered dead end). ``choose`` (called by
``planning.planner.choose_path``) sums the weighted costs over the allowed paths and takes the
cheapest; costs within ``tie_margin`` of the cheapest are near ties, broken by the highest
confidence. With only ``clearance`` and ``progress`` (weight 1) that is the paper's rule: the
clear path whose last waypoint is nearest the goal.

The critics, each in the robot frame ((K, T, 2) paths, origin excluded):

- ``clearance``: hard veto of a path blocked within its first ``length`` metres (0: its whole
  length) or shorter than ``min_length`` (a generator that sees no way ahead);
- ``progress``: distance [m] from the path's last waypoint to the target (the goal, or the
  route's carrot);
- ``route``: mean distance [m] of the path's waypoints from the way ahead (``ctx.route``: the
  coarse route from the robot's progress point on, past the carrot, or the way to a frontier
  being backtracked to), each clipped at ``radius``: at a junction the branch the route
  follows beats one that only ends near the carrot; no-op without a way;
- ``visited``: share of the path's waypoints within ``radius`` of places visited before
  (the navigator's memory), times the weight [m]: new ground is preferred;
- ``dead_end``: soft veto of a path whose last waypoint lies within ``radius`` of a remembered
  dead end;
- ``confidence``: the generator's confidence rescaled to [0, 1] over the K paths (1: the least
  confident), times the weight; 0 for generators without one;
- ``traversability``: the generator's predicted off-walkway share per path (``Plan.offwalk``,
  (K,)), times the weight; no-op for generators that do not report it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mtgnav.config import ConfigError

CRITICS = ("clearance", "progress", "route", "visited", "dead_end", "confidence", "traversability")
CriticName = Literal[
    "clearance", "progress", "route", "visited", "dead_end", "confidence", "traversability"
]


@dataclass
class PathContext:
    """What the critics judge: one plan's paths and what the robot knows.

    Attributes:
        trajectories: (K, T, 2) waypoints [m], robot frame, origin excluded.
        clear_length: (K,) [m] before a visible obstacle; path_length: (K,) [m].
        target: (2,) [m] robot frame: the goal or the route's carrot; None: no target.
        confidence: (K,) generator confidence (higher = better) or None.
        offwalk: (K,) predicted share of each path off the walkway, or None.
        route: (R, 2) [m] robot frame, the way ahead (route or backtracking way), or None.
        visited: (V, 2) [m] robot frame, places visited before (the memory's nodes).
        dead_ends: (D, 2) [m] robot frame, remembered dead ends.
    """

    trajectories: np.ndarray
    clear_length: np.ndarray
    path_length: np.ndarray
    target: np.ndarray | None = None
    confidence: np.ndarray | None = None
    offwalk: np.ndarray | None = None
    route: np.ndarray | None = None
    visited: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    dead_ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass
class CriticConfig:
    """One critic of ``NavigatorConfig.critics``: its name, weight and (per critic) a length
    [m] (clearance: check length) and a radius [m] (route, visited, dead_end); None: the
    default."""

    name: CriticName
    weight: float = 1.0
    length: float | None = None
    radius: float | None = None
    min_length: float | None = None

    def __post_init__(self) -> None:
        if self.name not in CRITICS:
            raise ConfigError(f"CriticConfig.name {self.name!r} is not one of {list(CRITICS)}")
        for key in ("weight", "length", "radius", "min_length"):
            value = getattr(self, key)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"critic {self.name!r}: {key} must be >= 0, got {value!r}")

    def build(self) -> Critic:
        """The critic this configures."""
        kw = {k: getattr(self, k) for k in ("length", "radius", "min_length")}
        return _CLASSES[self.name](self.weight, **{k: v for k, v in kw.items() if v is not None})


class Critic:
    """A critic: ``weight`` and ``score(ctx) -> (K,)`` unweighted costs (inf: vetoed);
    ``soft`` vetoes yield when they would leave no allowed path."""

    name = ""
    soft = False

    def __init__(self, weight: float = 1.0) -> None:
        self.weight = float(weight)

    def score(self, ctx: PathContext) -> np.ndarray:
        raise NotImplementedError


class Clearance(Critic):
    """Veto paths blocked within their first ``length`` m (0: whole path) or shorter than
    ``min_length`` m."""

    name = "clearance"

    def __init__(self, weight: float = 1.0, length: float = 0.0, min_length: float = 0.0):
        super().__init__(weight)
        self.length, self.min_length = float(length), float(min_length)

    def score(self, ctx: PathContext) -> np.ndarray:
        need = ctx.path_length if self.length <= 0 else np.minimum(ctx.path_length, self.length)
        bad = (ctx.clear_length < need - 1e-9) | (ctx.path_length < self.min_length)
        return np.where(bad, np.inf, 0.0)


class Progress(Critic):
    """Distance [m] from each path's last waypoint to the target (0 without one)."""

    name = "progress"

    def score(self, ctx: PathContext) -> np.ndarray:
        if ctx.target is None:
            return np.zeros(len(ctx.trajectories))
        return np.hypot(*(ctx.trajectories[:, -1] - ctx.target).T)


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance [m] (N,) from each point (N, 2) to a polyline (R, 2) (R >= 1)."""
    if len(line) == 1:
        return np.hypot(*(points - line[0]).T)
    a, b = line[:-1], line[1:]  # (S, 2)
    d = b - a
    dd = np.maximum((d * d).sum(axis=1), 1e-12)
    t = np.clip(((points[:, None] - a[None]) * d[None]).sum(axis=-1) / dd, 0.0, 1.0)
    foot = a[None] + t[..., None] * d[None]  # (N, S, 2)
    return np.hypot(*(points[:, None] - foot).transpose(2, 0, 1)).min(axis=1)


class RouteFollow(Critic):
    """Mean distance [m] of each path's waypoints from the way ahead (``ctx.route``), each
    clipped at ``radius`` m; 0 without a way."""

    name = "route"

    def __init__(self, weight: float = 1.0, radius: float = 15.0):
        super().__init__(weight)
        self.radius = float(radius)

    def score(self, ctx: PathContext) -> np.ndarray:
        k, t = ctx.trajectories.shape[:2]
        if ctx.route is None or len(ctx.route) == 0:
            return np.zeros(k)
        d = polyline_distance(ctx.trajectories.reshape(-1, 2), np.asarray(ctx.route))
        return np.minimum(d, self.radius).reshape(k, t).mean(axis=1)


class Visited(Critic):
    """Share of each path's waypoints within ``radius`` m of a visited place."""

    name = "visited"

    def __init__(self, weight: float = 1.0, radius: float = 2.5):
        super().__init__(weight)
        self.radius = float(radius)

    def score(self, ctx: PathContext) -> np.ndarray:
        k, t = ctx.trajectories.shape[:2]
        if len(ctx.visited) == 0:
            return np.zeros(k)
        pts = ctx.trajectories.reshape(-1, 1, 2) - ctx.visited[None]  # (K T, V, 2)
        near = np.hypot(pts[..., 0], pts[..., 1]).min(axis=1) < self.radius
        return near.reshape(k, t).mean(axis=1)


class DeadEnd(Critic):
    """Soft veto of paths ending within ``radius`` m of a remembered dead end."""

    name = "dead_end"
    soft = True

    def __init__(self, weight: float = 1.0, radius: float = 6.0):
        super().__init__(weight)
        self.radius = float(radius)

    def score(self, ctx: PathContext) -> np.ndarray:
        k = len(ctx.trajectories)
        if len(ctx.dead_ends) == 0:
            return np.zeros(k)
        gap = ctx.trajectories[:, -1, None, :] - ctx.dead_ends[None]  # (K, D, 2)
        into = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1) < self.radius
        return np.where(into, np.inf, 0.0)


class Confidence(Critic):
    """(max - c) / (max - min) of the confidences c (K,): 0 for the most confident path."""

    name = "confidence"

    def score(self, ctx: PathContext) -> np.ndarray:
        c = ctx.confidence
        if c is None:
            return np.zeros(len(ctx.trajectories))
        c = np.asarray(c, dtype=np.float64)
        span = float(c.max() - c.min())
        return (c.max() - c) / span if span > 0 else np.zeros(len(c))


class Traversability(Critic):
    """The predicted off-walkway share per path (``Plan.offwalk``); 0 when not reported."""

    name = "traversability"

    def score(self, ctx: PathContext) -> np.ndarray:
        if ctx.offwalk is None:
            return np.zeros(len(ctx.trajectories))
        return np.asarray(ctx.offwalk, dtype=np.float64)


_CLASSES: dict[str, type[Critic]] = {
    c.name: c
    for c in (Clearance, Progress, RouteFollow, Visited, DeadEnd, Confidence, Traversability)
}


def paper_critics(check_length: float = 0.0) -> list[Critic]:
    """The paper's rule: clearance (whole path, or ``check_length``) and progress."""
    return [Clearance(length=check_length), Progress()]


def evaluate(critics: list[Critic], ctx: PathContext) -> tuple[np.ndarray, np.ndarray]:
    """(total weighted cost (K,) with inf for vetoed paths, hard-vetoed (K,) bool).

    Critics run in order; a soft veto is dropped when it would leave no allowed path.
    """
    k = len(ctx.trajectories)
    total = np.zeros(k)
    hard = np.zeros(k, bool)
    for critic in critics:
        cost = np.asarray(critic.score(ctx), dtype=np.float64)
        veto = np.isinf(cost)
        if critic.soft:
            if np.all(veto | hard | np.isinf(total)):
                continue
            total = np.where(veto, np.inf, total)
        else:
            hard |= veto
        if critic.weight > 0:
            total = total + critic.weight * np.where(veto, 0.0, cost)
    return np.where(hard, np.inf, total), hard


def choose(
    critics: list[Critic], ctx: PathContext, tie_margin: float = 0.5
) -> tuple[int | None, np.ndarray, np.ndarray]:
    """(chosen index or None when every path is vetoed, costs (K,), hard-vetoed (K,)).

    The cheapest allowed path; costs within ``tie_margin`` of it are near ties, broken by the
    highest confidence (when the generator gives one).
    """
    cost, hard = evaluate(critics, ctx)
    allowed = np.flatnonzero(np.isfinite(cost))
    if len(allowed) == 0:
        return None, cost, hard
    best = allowed[np.argmin(cost[allowed])]
    near = allowed[cost[allowed] <= cost[best] + tie_margin]
    if ctx.confidence is None or len(near) == 1:
        return int(best), cost, hard
    return int(near[np.argmax(np.asarray(ctx.confidence)[near])]), cost, hard
