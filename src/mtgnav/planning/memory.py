"""The navigator's memory: a sparse graph of the places a robot has visited, its dead ends and
its frontiers, all in the map (odometry) frame.

- **Places**: a node wherever the robot is more than ``spacing`` metres from every node it
  has, joined to the node it came from (an edge); each node keeps the odometer reading [m]
  when it was made, so that the ground just driven is not taken for a revisit.
- **Dead ends**: where a recovery began (no clear path) or progress stalled.
- **Frontiers**: the last waypoints of clear paths seen but not taken (the branches not
  explored); one is forgotten once the robot comes within ``spacing`` of it or it lies within
  ``dead_end_radius`` of a dead end. At a dead end the navigator drives to the best frontier
  (``best_frontier``: nearest the goal, counting the way there at ``detour_weight``) instead
  of retrying the branch it came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mtgnav.config import ConfigError


@dataclass
class MemoryConfig:
    """Spacing of the place graph and frontier rules (lengths [m])."""

    spacing: float = 3.0  # a node every few metres
    recent: float = 12.0  # nodes made within this much driving are not "visited before"
    dead_end_radius: float = 6.0
    frontier_gap: float = 5.0  # frontiers closer than this to one kept are merged
    detour_weight: float = 0.5  # best frontier: |f - goal| + detour_weight |f - robot|
    max_frontiers: int = 200

    def __post_init__(self) -> None:
        for name in ("spacing", "dead_end_radius", "frontier_gap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"MemoryConfig.{name} must be > 0, got {value!r}")
        for name in ("recent", "detour_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"MemoryConfig.{name} must be >= 0, got {value!r}")
        if self.max_frontiers < 1:
            raise ConfigError(f"MemoryConfig.max_frontiers must be >= 1, got {self.max_frontiers}")


class PlaceGraph:
    """Places visited, dead ends and frontiers of one run (module docstring)."""

    def __init__(self, cfg: MemoryConfig | None = None) -> None:
        self.cfg = cfg or MemoryConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new run)."""
        self.nodes: list[np.ndarray] = []  # (2,) map frame
        self.made_at: list[float] = []  # odometer [m] when each node was made
        self.edges: list[tuple[int, int]] = []
        self.dead_ends: list[np.ndarray] = []
        self.frontiers: list[np.ndarray] = []
        self.current: int | None = None

    def visit(self, xy: np.ndarray, odometer: float) -> None:
        """The robot is at map-frame ``xy`` (2,) having driven ``odometer`` [m]: make a node
        when it is ``spacing`` from every node, move to the nearest node, forget frontiers
        reached."""
        xy = np.asarray(xy, dtype=np.float64)
        if self.nodes:
            d = np.hypot(*(np.asarray(self.nodes) - xy).T)
            near = int(np.argmin(d))
        if not self.nodes or d[near] > self.cfg.spacing:
            self.nodes.append(xy.copy())
            self.made_at.append(float(odometer))
            near = len(self.nodes) - 1
        if self.current is not None and near != self.current:
            edge = (min(self.current, near), max(self.current, near))
            if edge not in self.edges:
                self.edges.append(edge)
        self.current = near
        if self.frontiers:
            f = np.asarray(self.frontiers)
            keep = np.hypot(*(f - xy).T) > self.cfg.spacing
            self.frontiers = [p for p, k in zip(self.frontiers, keep, strict=True) if k]

    def visited(self, odometer: float) -> np.ndarray:
        """(V, 2) map-frame nodes made more than ``recent`` metres of driving ago."""
        old = [p for p, at in zip(self.nodes, self.made_at, strict=True)
               if odometer - at > self.cfg.recent]  # fmt: skip
        return np.asarray(old).reshape(-1, 2)

    def add_dead_end(self, xy: np.ndarray) -> None:
        """Remember a dead end at map-frame ``xy`` (2,) and drop the frontiers near it."""
        xy = np.asarray(xy, dtype=np.float64).copy()
        if not any(math.dist(xy, p) < 1.0 for p in self.dead_ends):
            self.dead_ends.append(xy)
        r = self.cfg.dead_end_radius
        self.frontiers = [f for f in self.frontiers if math.dist(f, xy) >= r]

    def add_frontiers(self, ends: np.ndarray) -> None:
        """Remember map-frame path ends (F, 2) not taken, except near a node, a dead end or a
        frontier already kept; the oldest go beyond ``max_frontiers``."""
        cfg = self.cfg
        for p in np.asarray(ends, dtype=np.float64).reshape(-1, 2):
            if any(math.dist(p, n) <= cfg.spacing for n in self.nodes):
                continue
            if any(math.dist(p, d) < cfg.dead_end_radius for d in self.dead_ends):
                continue
            if any(math.dist(p, f) < cfg.frontier_gap for f in self.frontiers):
                continue
            self.frontiers.append(p.copy())
        del self.frontiers[: max(0, len(self.frontiers) - cfg.max_frontiers)]

    def best_frontier(self, xy: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """The frontier (2,) minimising |f - goal| + detour_weight |f - xy|, or None."""
        if not self.frontiers:
            return None
        f = np.asarray(self.frontiers)
        cost = np.hypot(*(f - goal).T) + self.cfg.detour_weight * np.hypot(*(f - xy).T)
        return f[int(np.argmin(cost))].copy()

    def forget_frontier(self, xy: np.ndarray) -> None:
        """Drop the frontiers within ``spacing`` of map-frame ``xy`` (2,)."""
        self.frontiers = [f for f in self.frontiers if math.dist(f, xy) > self.cfg.spacing]
