"""The navigator's memory: a sparse graph of the places a robot has visited, its dead ends and
its frontiers, all in the map (odometry) frame.

- **Places**: a node wherever the robot is more than ``spacing`` metres from every node it
  has, joined to the node it came from (an edge); each node keeps the odometer reading [m]
  when it was made, so that the ground just driven is not taken for a revisit.
- **Dead ends**: where a recovery began (no clear path) or progress stalled.
- **Frontiers**: the last waypoints of clear paths seen but not taken (the branches not
  explored), each with the place it was seen from; one is forgotten once the robot comes
  within ``spacing`` of it or it lies within ``dead_end_radius`` of a dead end. At a dead end
  the navigator drives to the best frontier (``best_frontier``: nearest the goal, counting the
  way there at ``detour_weight``) instead of retrying the branch it came from.
- **The way there** (``way_to``): back along the place graph (the shortest chain of edges
  driven) to the place the frontier was seen from, then out to it: ground the robot has driven
  and a path it saw clear, so backtracking does not aim straight at a frontier behind a
  building and fall into the trap it is leaving. The way's length (graph distance plus the
  last leg) is what ``best_frontier`` counts; a frontier with no way (seen before the first
  place) counts the straight line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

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
        self.seen_from: list[int | None] = []  # per frontier: the place it was seen from
        self.current: int | None = None

    def _keep_frontiers(self, keep) -> None:
        """Keep the frontiers where ``keep`` (F,) is true (and their places)."""
        pairs = [fs for fs, k in zip(zip(self.frontiers, self.seen_from, strict=True), keep,
                                     strict=True) if k]  # fmt: skip
        self.frontiers = [f for f, _ in pairs]
        self.seen_from = [n for _, n in pairs]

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
            self._keep_frontiers(np.hypot(*(f - xy).T) > self.cfg.spacing)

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
        self._keep_frontiers([math.dist(f, xy) >= r for f in self.frontiers])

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
            self.seen_from.append(self.current)
        drop = max(0, len(self.frontiers) - cfg.max_frontiers)
        del self.frontiers[:drop], self.seen_from[:drop]

    def _graph_search(self) -> tuple[np.ndarray, np.ndarray]:
        """(distance (N,) [m] along edges from the current place, predecessor (N,))."""
        n = len(self.nodes)
        if self.current is None or not self.edges:
            dist = np.full(n, np.inf)
            if self.current is not None:
                dist[self.current] = 0.0
            return dist, np.full(n, -9999)
        e = np.asarray(self.edges)
        pts = np.asarray(self.nodes)
        w = np.hypot(*(pts[e[:, 0]] - pts[e[:, 1]]).T) + 1e-6
        graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=self.current,
                              return_predecessors=True)  # fmt: skip
        return dist, pred

    def way_lengths(self, xy: np.ndarray) -> np.ndarray:
        """(F,) [m] length of the way from map-frame ``xy`` (2,) to each frontier: along the
        place graph to the place it was seen from, then straight out (module docstring)."""
        f = np.asarray(self.frontiers).reshape(-1, 2)
        straight = np.hypot(*(f - xy).T)
        if self.current is None:
            return straight
        dist, _ = self._graph_search()
        pts = np.asarray(self.nodes)
        here = math.dist(xy, pts[self.current])
        out = straight.copy()
        for i, n in enumerate(self.seen_from):
            if n is not None and np.isfinite(dist[n]):
                out[i] = here + dist[n] + math.dist(pts[n], f[i])
        return out

    def best_frontier(self, xy: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """The frontier (2,) minimising |f - goal| + detour_weight x (the way's length from
        ``xy``), or None."""
        if not self.frontiers:
            return None
        f = np.asarray(self.frontiers)
        cost = np.hypot(*(f - goal).T) + self.cfg.detour_weight * self.way_lengths(xy)
        return f[int(np.argmin(cost))].copy()

    def way_to(self, frontier: np.ndarray) -> np.ndarray:
        """(M, 2) map-frame way from the current place to the kept frontier nearest
        ``frontier`` (2,): the places along the graph to where it was seen from, then the
        frontier (just the frontier when it has no way)."""
        frontier = np.asarray(frontier, dtype=np.float64)
        if not self.frontiers:
            return frontier[None].copy()
        i = int(np.argmin(np.hypot(*(np.asarray(self.frontiers) - frontier).T)))
        n = self.seen_from[i]
        dist, pred = self._graph_search()
        if n is None or self.current is None or not np.isfinite(dist[n]):
            return frontier[None].copy()
        chain = [n]
        while chain[-1] != self.current:
            chain.append(int(pred[chain[-1]]))
        pts = np.asarray(self.nodes)[chain[::-1]]
        return np.vstack([pts, frontier[None]])

    def forget_frontier(self, xy: np.ndarray) -> None:
        """Drop the frontiers within ``spacing`` of map-frame ``xy`` (2,)."""
        self._keep_frontiers([math.dist(f, xy) > self.cfg.spacing for f in self.frontiers])
