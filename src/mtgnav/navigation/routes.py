"""Benchmark routes as a walkway router over OpenStreetMap would give them: from a degraded
copy of the campus's walkway graph, never from the true map.

**The walkway graph** (``walkway_graph``) is the skeleton of the ground the robot's centre may
occupy (the world's costmap: traversable, the robot radius from its edge), thinned with
``skimage.morphology.skeletonize`` and traced into junctions (nodes) and the walkway centre
lines between them (edges, polylines resampled every ``spacing`` metres). Skeleton spurs shorter
than ``spur_length`` (artefacts at corners and in plazas) are pruned, and nodes left with two
edges merged, so that an edge is one walkway between two junctions or a junction and a dead end.

**The degraded copy** (``degrade``, seeded: in the benchmark by the pair's seed), what such a
router's map gets wrong:

- *small paths missing*: each dead-end edge shorter than ``small_length`` is dropped with
  probability ``small_drop`` (short spurs to entrances, dead-end alleys);
- *edges dropped*: a share drawn from ``drop_fraction`` of the other edges, at random;
- *lateral offsets*: every kept edge is shifted sideways by a smooth offset (a constant plus a
  slow sinusoid, wavelength from ``offset_wavelength``) whose size lies in ``offset`` (3-10 m)
  all along the edge's interior, to the side of a direction that turns slowly over the map (so
  a walkway's edges on either side of a junction shift alike, as a misaligned map layer does);
  within ``taper`` metres of a junction the edges blend into the junction's shared displaced
  position (the mean of their offsets there), so the degraded graph stays connected where the
  true one is.

**The route** (``degraded_route``) is the shortest path on the degraded graph between its
points nearest the start and the goal (on the connected part of the graph nearest both, within
30 m, as a router snaps to routable ways), with the start and goal themselves at its ends;
when no part of the degraded graph serves both, the route is the straight line (``fallback``
says so; the benchmark counts how often).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from mtgnav.config import ConfigError
from mtgnav.navigation.world import NavWorld

_ROUTE_STREAM = 0x5EED_0A7E  # the route's random stream within a pair's seed
_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass
class Edge:
    """One walkway between nodes ``a`` and ``b``: its centre line (P, 2) [m] from node a's
    position to node b's, and the walkway's median width [m]."""

    a: int
    b: int
    points: np.ndarray
    width: float

    @property
    def length(self) -> float:
        return float(np.hypot(*np.diff(self.points, axis=0).T).sum())


@dataclass
class WalkwayGraph:
    """Junctions and dead ends (``nodes`` (V, 2), map frame [m]) joined by walkway ``edges``."""

    nodes: np.ndarray
    edges: list[Edge]

    def degree(self) -> np.ndarray:
        """(V,) number of edges at each node."""
        deg = np.zeros(len(self.nodes), dtype=np.int64)
        for e in self.edges:
            deg[e.a] += 1
            deg[e.b] += 1
        return deg

    def components(self) -> np.ndarray:
        """(V,) connected-component label of each node."""
        n = len(self.nodes)
        rows = [e.a for e in self.edges]
        cols = [e.b for e in self.edges]
        adj = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
        return connected_components(adj, directed=False)[1]


@dataclass
class DegradeConfig:
    """How a router's walkway map differs from the true one (module docstring; lengths [m])."""

    drop_fraction: tuple[float, float] = (0.10, 0.20)
    small_length: float = 25.0
    small_drop: float = 0.7
    offset: tuple[float, float] = (3.0, 10.0)
    offset_wavelength: tuple[float, float] = (40.0, 120.0)
    taper: float = 10.0
    smooth: float = 8.0  # directions and shifted lines are averaged over +-this [m]

    def __post_init__(self) -> None:
        for name in ("drop_fraction", "offset", "offset_wavelength"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ConfigError(f"DegradeConfig.{name} needs 0 <= low <= high, got {lo, hi}")
        if self.drop_fraction[1] >= 1:
            raise ConfigError(f"DegradeConfig.drop_fraction must be < 1: {self.drop_fraction}")
        if not 0 <= self.small_drop <= 1:
            raise ConfigError(f"DegradeConfig.small_drop must be in [0, 1]: {self.small_drop}")
        for name in ("small_length", "taper", "smooth"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"DegradeConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.offset_wavelength[0] <= 0:
            raise ConfigError("DegradeConfig.offset_wavelength must be > 0")


@dataclass
class Degraded:
    """A degraded walkway graph and what was done to it (edge indices into the true graph)."""

    graph: WalkwayGraph
    dropped_small: list[int] = field(default_factory=list)
    dropped_random: list[int] = field(default_factory=list)
    kept: list[int] = field(default_factory=list)
    offsets: list[np.ndarray] = field(default_factory=list)  # (P,) signed lateral, per kept edge
    blend: list[np.ndarray] = field(default_factory=list)  # (P,) 1 where the full offset applies


def _trace(skel: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int, list[tuple[int, int]]]]]:
    """Node labels (H, W) int (0: none) of a skeleton's junction and end pixels, and its chains
    (node a, node b, pixels from a to b)."""
    deg = ndimage.convolve(skel.astype(np.int32), np.ones((3, 3), np.int32), mode="constant")
    deg = np.where(skel, deg - 1, 0)
    node_px = skel & (deg != 2)
    labels, _ = ndimage.label(node_px, structure=np.ones((3, 3)))
    h, w = skel.shape
    visited = np.zeros_like(skel)
    chains = []
    for r0, c0 in np.argwhere(node_px):
        a = int(labels[r0, c0])
        for dr, dc in _NEIGHBOURS:
            r, c = r0 + dr, c0 + dc
            if not (0 <= r < h and 0 <= c < w) or not skel[r, c]:
                continue
            if labels[r, c] or visited[r, c]:  # (8-adjacent node pixels share a label)
                continue
            path = [(r0, c0), (r, c)]
            visited[r, c] = True
            end = None
            while end is None:
                cr, cc = path[-1]
                nxt = None
                for er, ec in _NEIGHBOURS:
                    qr, qc = cr + er, cc + ec
                    if not (0 <= qr < h and 0 <= qc < w) or not skel[qr, qc]:
                        continue
                    if labels[qr, qc] and (labels[qr, qc] != a or len(path) > 2):
                        end = (qr, qc)
                        break
                    if not labels[qr, qc] and not visited[qr, qc]:
                        nxt = (qr, qc)
                if end is not None:
                    path.append(end)
                    break
                if nxt is None:
                    break  # a dangling pixel of a staircase: the chain ends without a node
                visited[nxt] = True
                path.append(nxt)
            if end is not None:
                chains.append((a, int(labels[end]), path))
    return labels, chains


def _smooth(points: np.ndarray, k: int) -> np.ndarray:
    """A polyline (P, 2) averaged over ``2 k + 1`` neighbouring points (mirrored about its ends,
    so that its ends stay and straight lines are kept)."""
    k = min(k, (len(points) - 1) // 2)
    if k < 1:
        return points.copy()
    pad = np.pad(points, ((k, k), (0, 0)), mode="reflect", reflect_type="odd")  # lines stay
    box = np.ones(2 * k + 1) / (2 * k + 1)
    return np.stack([np.convolve(pad[:, i], box, "valid") for i in range(2)], axis=-1)


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """A polyline (P, 2) resampled every ``spacing`` [m] and smoothed over about 3 samples (the
    skeleton's pixel staircase), its ends kept."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    if s[-1] < 1e-9:
        return points[[0, -1]]
    n = max(2, math.ceil(s[-1] / spacing) + 1)
    t = np.linspace(0.0, s[-1], n)
    out = np.stack([np.interp(t, s, points[:, i]) for i in range(2)], axis=-1)
    out[1:-1] = _smooth(out, 1)[1:-1]
    return out


def walkway_graph(world: NavWorld, spacing: float = 2.0, spur_length: float = 4.0) -> WalkwayGraph:
    """The walkway graph of a world's traversable ground (module docstring)."""
    from skimage.morphology import skeletonize

    cm = world.costmap
    skel = skeletonize(cm.free)
    labels, chains = _trace(skel)
    frame = cm.frame
    n_nodes = int(labels.max())
    cells = np.argwhere(labels > 0)
    sums = np.zeros((n_nodes + 1, 2))
    np.add.at(sums, labels[cells[:, 0], cells[:, 1]], frame.cell_centre(cells))
    counts = np.bincount(labels[cells[:, 0], cells[:, 1]], minlength=n_nodes + 1)
    nodes = sums[1:] / np.maximum(counts[1:], 1)[:, None]
    width = 2.0 * cm.clearance  # across the walkway, edge to edge of its traversable ground
    edges = []
    for a, b, px in chains:
        rc = np.asarray(px)
        pts = frame.cell_centre(rc)
        pts[0], pts[-1] = nodes[a - 1], nodes[b - 1]
        edges.append(Edge(a - 1, b - 1, pts, float(np.median(width[rc[:, 0], rc[:, 1]]))))
    graph = _simplify(WalkwayGraph(nodes, edges), spur_length)
    for e in graph.edges:
        e.points = _resample(e.points, spacing)
    return graph


def _simplify(graph: WalkwayGraph, spur_length: float) -> WalkwayGraph:
    """Prune dead-end spurs shorter than ``spur_length``, drop self-loops, merge nodes of degree
    two, renumber the nodes that still have edges."""
    edges = [e for e in graph.edges if e.a != e.b or e.length > spur_length]
    for _ in range(3):
        deg = WalkwayGraph(graph.nodes, edges).degree()
        edges = [
            e for e in edges if not (e.length < spur_length and (deg[e.a] == 1) != (deg[e.b] == 1))
        ]
    changed = True
    while changed:
        changed = False
        deg = WalkwayGraph(graph.nodes, edges).degree()
        for v in np.flatnonzero(deg == 2):
            two = [i for i, e in enumerate(edges) if v in (e.a, e.b)]
            if len(two) != 2 or two[0] == two[1]:
                continue
            e1, e2 = edges[two[0]], edges[two[1]]
            if e1.a == e1.b or e2.a == e2.b or {e1.a, e1.b} == {e2.a, e2.b}:
                continue
            p1 = e1.points if e1.b == v else e1.points[::-1]
            p2 = e2.points if e2.a == v else e2.points[::-1]
            u = e1.a if e1.b == v else e1.b
            w = e2.b if e2.a == v else e2.a
            l1, l2 = e1.length, e2.length
            width = (e1.width * l1 + e2.width * l2) / max(l1 + l2, 1e-9)
            merged = Edge(u, w, np.vstack([p1, p2[1:]]), width)
            edges = [e for i, e in enumerate(edges) if i not in two] + [merged]
            changed = True
            break
    used = sorted({v for e in edges for v in (e.a, e.b)})
    index = {v: i for i, v in enumerate(used)}
    for e in edges:
        e.a, e.b = index[e.a], index[e.b]
    return WalkwayGraph(graph.nodes[used] if used else np.zeros((0, 2)), edges)


def _normals(points: np.ndarray, k: int) -> np.ndarray:
    """Unit left normals (P, 2) of a polyline (P, 2), its direction averaged over ``2 k + 1``
    points."""
    t = np.gradient(_smooth(points, k), axis=0) if len(points) > 2 else np.diff(points, axis=0)
    t = np.broadcast_to(t, points.shape) if len(t) == 1 else t
    t = t / np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
    return np.stack([-t[:, 1], t[:, 0]], axis=-1)


def degrade(graph: WalkwayGraph, seed: int, cfg: DegradeConfig | None = None) -> Degraded:
    """A degraded copy of ``graph`` (module docstring), deterministic in ``seed``."""
    cfg = cfg or DegradeConfig()
    rng = np.random.default_rng(np.random.SeedSequence([seed, _ROUTE_STREAM]))
    deg = graph.degree()
    n = len(graph.edges)
    small = [
        i
        for i, e in enumerate(graph.edges)
        if e.length < cfg.small_length and (deg[e.a] == 1 or deg[e.b] == 1)
    ]
    dropped_small = [i for i in small if rng.random() < cfg.small_drop]
    small_set = set(small)
    rest = [i for i in range(n) if i not in small_set]
    n_drop = round(rng.uniform(*cfg.drop_fraction) * len(rest))
    dropped_random = sorted(int(i) for i in rng.choice(rest, size=n_drop, replace=False))
    gone = set(dropped_small) | set(dropped_random)
    kept = [i for i in range(n) if i not in gone]
    lo, hi = cfg.offset
    heading, swing = rng.uniform(0, 2 * math.pi), rng.uniform(0, math.pi / 2)
    wave_dir = rng.uniform(0, 2 * math.pi)
    k_vec = 2 * math.pi / 300.0 * np.array([math.cos(wave_dir), math.sin(wave_dir)])
    phase0 = rng.uniform(0, 2 * math.pi)

    def field(xy: np.ndarray) -> np.ndarray:
        """The side every walkway near ``xy`` shifts to: a unit vector turning slowly (300 m)."""
        a = heading + swing * math.sin(float(k_vec @ xy) + phase0)
        return np.array([math.cos(a), math.sin(a)])

    shifts = {}
    for i in kept:
        e = graph.edges[i]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(e.points, axis=0).T))])
        step = s[-1] / max(len(s) - 1, 1)
        k = max(1, round(cfg.smooth / max(step, 1e-9)))
        amp = rng.uniform(0.0, min(1.5, (hi - lo) / 2))
        mean = rng.uniform(lo + amp, hi - amp)
        wave = rng.uniform(*cfg.offset_wavelength)
        phase = rng.uniform(0, 2 * math.pi)
        mid = e.points[len(e.points) // 2]
        sign = 1.0 if _normals(e.points, k)[len(e.points) // 2] @ field(mid) >= 0 else -1.0
        offset = sign * (mean + amp * np.sin(2 * math.pi * s / wave + phase))
        shifts[i] = (s, offset, _normals(e.points, k) * offset[:, None], k)
    ends: dict[int, list[np.ndarray]] = {}
    for i in kept:
        e, vec = graph.edges[i], shifts[i][2]
        ends.setdefault(e.a, []).append(vec[0])
        ends.setdefault(e.b, []).append(vec[-1])
    used = sorted(ends)
    index = {v: j for j, v in enumerate(used)}
    moved = {v: np.mean(ends[v], axis=0) for v in used}
    nodes = np.array([graph.nodes[v] + moved[v] for v in used]).reshape(-1, 2)
    out = Degraded(WalkwayGraph(nodes, []), dropped_small, dropped_random, kept)
    for i in kept:
        e = graph.edges[i]
        s, offset, vec, k = shifts[i]
        length = s[-1]
        # from each junction (a node with other kept edges; not at a dead end) over ``taper`` m
        from_a = s if len(ends[e.a]) > 1 else np.full_like(s, np.inf)
        from_b = length - s if len(ends[e.b]) > 1 else np.full_like(s, np.inf)
        blend = np.clip(np.minimum(from_a, from_b) / max(cfg.taper, 1e-9), 0.0, 1.0)
        u = (s / max(length, 1e-9))[:, None]
        end_shift = (1 - u) * moved[e.a] + u * moved[e.b]  # the junctions' shifts, blended
        shifted = _smooth(e.points + vec, k)  # rounds the loops an offset wider than a bend makes
        pts = blend[:, None] * shifted + (1 - blend)[:, None] * (e.points + end_shift)
        pts[0], pts[-1] = nodes[index[e.a]], nodes[index[e.b]]
        out.graph.edges.append(Edge(index[e.a], index[e.b], pts, e.width))
        out.offsets.append(offset)
        out.blend.append(blend)
    return out


@dataclass
class RoutePlan:
    """A benchmark route: map-frame points (N, 2) [m] from the start to the goal, and whether it
    is the straight-line fallback (the degraded graph does not connect them)."""

    points: np.ndarray
    fallback: bool


def graph_route(
    graph: WalkwayGraph, start: np.ndarray, goal: np.ndarray, snap: float = 30.0
) -> RoutePlan:
    """The shortest path on ``graph`` from ``start`` to ``goal`` (2,), with them at its ends.

    As a router snaps to the routable ways near the requested points: among the connected parts
    of the graph with a point within ``snap`` [m] of both, the one nearest them (summed); its
    points nearest the start and the goal are the path's ends. The straight line when no part
    serves both."""
    start, goal = np.asarray(start, np.float64)[:2], np.asarray(goal, np.float64)[:2]
    straight = RoutePlan(np.stack([start, goal]), True)
    if not graph.edges:
        return straight
    verts = [graph.nodes]
    rows, cols, lengths = [], [], []
    nv = len(graph.nodes)
    for e in graph.edges:
        inner = e.points[1:-1]
        ids = [e.a, *range(nv, nv + len(inner)), e.b]
        nv += len(inner)
        verts.append(inner)
        pts = e.points
        rows += ids[:-1]
        cols += ids[1:]
        lengths += list(np.hypot(*np.diff(pts, axis=0).T) + 1e-6)
    xy = np.vstack(verts)
    adj = coo_matrix((lengths, (rows, cols)), shape=(nv, nv)).tocsr()
    label = connected_components(adj, directed=False)[1]
    d_start, d_goal = np.hypot(*(xy - start).T), np.hypot(*(xy - goal).T)
    best = None  # (snap distances, start vertex, goal vertex) over the components
    for c in np.unique(label):
        ids = np.flatnonzero(label == c)
        i, j = ids[np.argmin(d_start[ids])], ids[np.argmin(d_goal[ids])]
        if max(d_start[i], d_goal[j]) <= snap and (
            best is None or d_start[i] + d_goal[j] < best[0]
        ):
            best = (d_start[i] + d_goal[j], int(i), int(j))
    if best is None:
        return straight
    _, src, dst = best
    dist, pred = dijkstra(adj, directed=False, indices=src, return_predecessors=True)
    chain = [dst]
    while chain[-1] != src:
        chain.append(int(pred[chain[-1]]))
    path = xy[chain[::-1]]
    return RoutePlan(np.vstack([start[None], path, goal[None]]), False)


def degraded_route(
    graph: WalkwayGraph, start: np.ndarray, goal: np.ndarray, seed: int,
    cfg: DegradeConfig | None = None,
) -> RoutePlan:  # fmt: skip
    """The benchmark's route for one pair: ``graph_route`` on ``degrade(graph, seed, cfg)``."""
    return graph_route(degrade(graph, seed, cfg).graph, start, goal)
