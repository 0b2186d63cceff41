"""Procedural university campuses as semantic maps.

A campus is a few roads (with curbs, crosswalks with ramps and roadside sidewalks, some with a
grass verge) crossing a lawn; buildings (rectangles and L shapes) ringed by sidewalks; plazas; an
occasional pond; lawn paths that join building entrances, plazas and the road sidewalks (straight
and dog-leg, with junctions, loops and dead ends); trees and bushes, many right beside the
paths; and near obstacles on the paved ground (class OBSTACLE): bollards, benches, parked cars and
bikes, fences across dead ends, construction barriers, walled dead-end alleys and walled halls
with columns. Shapes are drawn on boolean layers in map-frame metres and composed once, so a
200 m x 200 m world at 0.1 m takes well under a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations
from typing import NamedTuple

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from mtgnav.config import ConfigError
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap

Range = tuple[float, float]

_COARSE = 0.5  # cell size of the placement and clearance grids [m]
# Codes of the road layer; a larger code wins where the bands of two roads overlap.
_VERGE, _WALK, _CURB, _ROAD, _XWALK = 1, 2, 3, 4, 5


_RANGES = (
    "road_width",
    "curb_width",
    "sidewalk_width",
    "verge_width",
    "crosswalk_width",
    "building_size",
    "apron_width",
    "plaza_size",
    "path_width",
    "tree_radius",
    "pond_size",
)
_PROBABILITIES = (
    "t_junction_prob",
    "verge_prob",
    "l_shape_prob",
    "loop_prob",
    "dogleg_prob",
    "path_tree_prob",
    "hedge_prob",
    "pond_prob",
    "parking_prob",
    "bike_rack_prob",
    "fence_prob",
)
_DENSITIES = (
    "building_density",
    "plaza_density",
    "hub_density",
    "dead_end_density",
    "tree_density",
    "bush_density",
    "bollard_row_density",
    "bench_density",
    "barrier_density",
    "alley_density",
    "hall_density",
)


# Bounds of a campus: it is generated from a user's numbers (``world generate --size``, a
# dataset config), and its grid and object counts follow from them.
MAX_SIZE_M = 5000.0  # [m] per side
MAX_CELLS = 64_000_000  # grid cells (64 MB of classes; 800 m x 800 m at 0.1 m)
MAX_DENSITY = 1000.0  # objects per hectare


@dataclass
class CampusConfig:
    """Size and density knobs of a procedural campus.

    Lengths are in metres, densities are counts per hectare (10,000 m^2) of the world unless
    noted, ranges are (low, high) and sampled uniformly, probabilities lie in [0, 1].
    """

    size_m: tuple[float, float] = (200.0, 200.0)  # (east-west, north-south) extent
    resolution: float = 0.1  # cell size
    road_spacing: float = 100.0  # mean distance between parallel roads
    road_width: Range = (6.0, 8.0)
    road_angle_jitter_deg: float = 5.0  # roads deviate this much from east-west / north-south
    t_junction_prob: float = 0.35  # share of further north-south roads ending at a T-junction
    curb_width: Range = (0.2, 0.3)
    sidewalk_width: Range = (1.5, 3.0)  # roadside sidewalks
    verge_prob: float = 0.3  # share of road sides with a grass strip between curb and sidewalk
    verge_width: Range = (1.0, 2.5)
    crosswalk_width: Range = (3.0, 4.5)
    crosswalk_spacing: float = 70.0  # mean interval of mid-block crosswalks along a road
    building_density: float = 3.0
    building_size: Range = (10.0, 40.0)
    l_shape_prob: float = 0.4
    apron_width: Range = (1.5, 3.0)  # sidewalk ring around a building
    plaza_density: float = 0.75
    plaza_size: Range = (10.0, 24.0)
    path_width: Range = (1.5, 3.0)  # lawn paths
    hub_density: float = 6.0  # extra lawn points that paths may branch at
    max_path_length: float = 60.0  # longest straight lawn path
    loop_prob: float = 0.25  # chance that a spare short path is added, closing a loop
    dogleg_prob: float = 0.4  # chance that a path runs as two axis-aligned legs
    dead_end_density: float = 2.0
    tree_density: float = 60.0  # lawn trees per hectare of lawn
    tree_radius: Range = (0.5, 1.5)  # radius of the blocked area around a trunk
    path_tree_prob: float = 0.35  # chance of a tree at each slot (every 6-14 m) along a path
    bush_density: float = 30.0  # bush patches per hectare of lawn
    hedge_prob: float = 0.3  # chance of a hedge along a building side or lawn path
    pond_prob: float = 0.5
    pond_size: Range = (8.0, 20.0)
    # Near obstacles (class OBSTACLE, painted over sidewalk only).
    bollard_row_density: float = 2.5  # rows of bollards along roadside sidewalks / plaza edges
    bench_density: float = 5.0  # benches beside lawn paths and on plazas
    parking_prob: float = 0.5  # chance that a plaza holds a row of parked cars
    bike_rack_prob: float = 0.5  # chance that a plaza holds a bike rack (3-8 bikes)
    fence_prob: float = 0.6  # chance that a dead-end path is closed by a fence or wall
    barrier_density: float = 3.0  # construction barriers across walkways
    alley_density: float = 1.5  # dead-end alleys, 2-4 m wide, running into a building wall
    hall_density: float = 0.5  # walled halls with doorways and a grid of columns

    def __post_init__(self) -> None:
        if len(self.size_m) != 2 or not all(math.isfinite(s) and s >= 40.0 for s in self.size_m):
            raise ConfigError(
                "CampusConfig.size_m must be two finite extents of at least 40 m, got "
                f"{self.size_m}"
            )
        if max(self.size_m) > MAX_SIZE_M:
            raise ConfigError(
                f"CampusConfig.size_m {self.size_m} exceeds the bound {MAX_SIZE_M:g} m per side"
            )
        if not (math.isfinite(self.resolution) and 0.0 < self.resolution <= 0.5):
            raise ConfigError(
                f"CampusConfig.resolution must lie in (0, 0.5] m, got {self.resolution}"
            )
        cells = (self.size_m[0] / self.resolution) * (self.size_m[1] / self.resolution)
        if cells > MAX_CELLS:
            raise ConfigError(
                f"CampusConfig: size_m {self.size_m} at resolution {self.resolution} m makes "
                f"{cells:,.0f} cells, more than the bound {MAX_CELLS:,}"
            )
        for name in _RANGES:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ConfigError(
                    f"CampusConfig.{name} must be a range 0 < low <= high, got {(lo, hi)}"
                )
        if self.curb_width[0] < self.resolution:
            raise ConfigError(
                f"CampusConfig.curb_width {self.curb_width} must be at least one cell "
                f"({self.resolution} m) "
                "so that every road stays fenced by curb cells"
            )
        for name in _PROBABILITIES:
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(
                    f"CampusConfig.{name} must lie in [0, 1], got {getattr(self, name)}"
                )
        for name in _DENSITIES:
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ConfigError(
                    f"CampusConfig.{name} must be a finite density >= 0, got {getattr(self, name)}"
                )
            if getattr(self, name) > MAX_DENSITY:
                raise ConfigError(
                    f"CampusConfig.{name} {getattr(self, name):g} exceeds the bound "
                    f"{MAX_DENSITY:g} per hectare"
                )
        if not self.road_spacing >= 30.0:
            raise ConfigError(
                f"CampusConfig.road_spacing must be at least 30 m, got {self.road_spacing}"
            )
        if not self.crosswalk_spacing > 0.0:
            raise ConfigError(
                f"CampusConfig.crosswalk_spacing must be positive, got {self.crosswalk_spacing}"
            )
        if not self.max_path_length >= 5.0:
            raise ConfigError(
                f"CampusConfig.max_path_length must be at least 5 m, got {self.max_path_length}"
            )
        if not 0.0 <= self.road_angle_jitter_deg <= 30.0:
            raise ConfigError(
                "CampusConfig.road_angle_jitter_deg must lie in [0, 30], got "
                f"{self.road_angle_jitter_deg}"
            )


def segment_polygon(p0: np.ndarray, p1: np.ndarray, width: float) -> np.ndarray:
    """Corners (4, 2) of the flat-ended band of ``width`` [m] centred on segment p0-p1."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    d = p1 - p0
    n = math.hypot(d[0], d[1])
    d = d / n if n > 0 else np.array([1.0, 0.0])
    off = np.array([-d[1], d[0]]) * (width / 2)
    return np.stack([p0 + off, p1 + off, p1 - off, p0 - off])


def rectangle_polygon(centre: np.ndarray, size: tuple[float, float], angle: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle of ``size`` = (along, across) [m] turned by ``angle`` [rad]."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(angle), math.sin(angle)
    return np.asarray(centre, dtype=np.float64) + _turn(local, c, s)


def _turn(local: np.ndarray, c: float, s: float) -> np.ndarray:
    """Points (N, 2) turned by the angle of cosine ``c`` and sine ``s``, written out rather than
    a matrix product: BLAS may fuse or reorder it by CPU, and the map must not depend on that."""
    x, y = local[:, 0], local[:, 1]
    return np.stack([x * c - y * s, x * s + y * c], axis=-1)


def _inset(px: np.ndarray, d: float) -> np.ndarray:
    """Move every edge of a convex polygon (N, 2) inwards by ``d``; unchanged if that fails."""
    px = px[np.any(np.abs(px - np.roll(px, -1, axis=0)) > 1e-9, axis=1)]
    if len(px) < 3:
        return px
    e = np.roll(px, -1, axis=0) - px  # edge i runs from vertex i to vertex i + 1
    area2 = np.sum(px[:, 0] * np.roll(px[:, 1], -1) - np.roll(px[:, 0], -1) * px[:, 1])
    n = (
        np.stack([-e[:, 1], e[:, 0]], axis=-1)
        * (np.sign(area2) / np.linalg.norm(e, axis=1))[:, None]
    )
    c = (n * px).sum(axis=1) + d  # offset edge i: n_i . p = c_i
    a = np.stack([np.roll(n, 1, axis=0), n], axis=1)  # vertex i lies on edges i - 1 and i
    b = np.stack([np.roll(c, 1), c], axis=1)
    if np.any(np.abs(np.linalg.det(a)) < 1e-9):
        return px
    out = np.linalg.solve(a, b[..., None])[..., 0]
    shrunk = np.sum(out[:, 0] * np.roll(out[:, 1], -1) - np.roll(out[:, 0], -1) * out[:, 1])
    return out if shrunk * area2 > 0 else px


class Canvas:
    """A boolean layer (H, W) on a map grid, drawn with map-frame shapes [m].

    PIL's pixel (i, j) spans [i, i+1) x [j, j+1) like a map cell, so map-frame points only need
    shifting and scaling, and image row j is map row j (y northwards): no flip. PIL fills every
    pixel an outline touches, so shapes are shrunk slightly first (polygons by 1/3 pixel, discs
    by 1/2 pixel in radius): the filled cells then match the cells whose centres lie inside
    without bias in area.
    """

    def __init__(
        self, shape: tuple[int, int], resolution: float, origin: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        self.shape = shape
        self.resolution = resolution
        self.origin = np.asarray(origin, dtype=np.float64)
        self._img = Image.new("1", (shape[1], shape[0]))
        self._draw = ImageDraw.Draw(self._img)

    def _px(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=np.float64) - self.origin) / self.resolution

    def polygon(self, xy: np.ndarray) -> None:
        """Fill the convex polygon with vertices (N, 2) [m]."""
        px = _inset(self._px(xy).reshape(-1, 2), 1.0 / 3.0)
        self._draw.polygon([tuple(p) for p in px.tolist()], fill=1)

    def disc(self, centre: np.ndarray, radius: float) -> None:
        """Fill the disc of ``radius`` [m] about ``centre`` (2,)."""
        x, y = self._px(centre)
        r = max(radius / self.resolution - 0.5, 0.0)
        self._draw.ellipse([x - r, y - r, x + r, y + r], fill=1)

    def segment(self, p0: np.ndarray, p1: np.ndarray, width: float, round_ends: bool = True):
        """Fill the band of ``width`` [m] along p0-p1, with round ends so that joints close."""
        self.polygon(segment_polygon(p0, p1, width))
        if round_ends:
            self.disc(p0, width / 2)
            self.disc(p1, width / 2)

    def mask(self) -> np.ndarray:
        """The layer as an (H, W) bool array, row = y."""
        return np.asarray(self._img, dtype=bool)


def _block_any(mask: np.ndarray, k: int) -> np.ndarray:
    """Coarsen a bool grid (H, W) by ``k``: True where any cell of a k x k block is True."""
    if k == 1:
        return mask.copy()
    h, w = mask.shape
    pad = np.zeros((-(-h // k) * k, -(-w // k) * k), dtype=bool)
    pad[:h, :w] = mask
    return pad.reshape(pad.shape[0] // k, k, pad.shape[1] // k, k).any(axis=(1, 3))


def _angle_gap(headings: list[float], x: float) -> float:
    """Smallest angle [rad] between heading x and any of ``headings`` (pi when none)."""
    return min(
        (abs((h - x + math.pi) % (2 * math.pi) - math.pi) for h in headings), default=math.pi
    )


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


@dataclass
class _Road:
    """A straight road from ``p0`` along unit ``d`` for ``length`` [m]; side 0 is the left."""

    p0: np.ndarray
    d: np.ndarray
    length: float
    width: float
    curb: float
    verge: np.ndarray  # (2,) grass strip between curb and sidewalk, left / right [m]
    walk: np.ndarray  # (2,) sidewalk width, left / right [m]

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.d[1], self.d[0]])

    def at(self, u, v) -> np.ndarray:
        """Map-frame points (..., 2) at distance u along and v left of the centre line [m]."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        return self.p0 + u[..., None] * self.d + v[..., None] * self.normal

    def outer(self, side: int) -> float:
        """Distance from the centre line to the lawn edge of the sidewalk on ``side`` [m]."""
        return self.width / 2 + self.curb + self.verge[side] + self.walk[side]


class _Rect(NamedTuple):
    """A rotated rectangle: centre [m], size (along, across) [m], angle [rad]."""

    centre: np.ndarray
    size: tuple[float, float]
    angle: float

    def grown(self, margin: float) -> _Rect:
        """The rectangle with every side pushed out by ``margin`` [m]."""
        return _Rect(
            self.centre, (self.size[0] + 2 * margin, self.size[1] + 2 * margin), self.angle
        )

    def polygon(self) -> np.ndarray:
        return rectangle_polygon(self.centre, self.size, self.angle)

    def points(self, step: float) -> np.ndarray:
        """A lattice of points (N, 2) covering the rectangle at spacing ``step`` [m]."""
        a = np.linspace(-self.size[0] / 2, self.size[0] / 2, int(self.size[0] / step) + 2)
        b = np.linspace(-self.size[1] / 2, self.size[1] / 2, int(self.size[1] / step) + 2)
        la, lb = (g.ravel() for g in np.meshgrid(a, b))
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.stack([la * c - lb * s, la * s + lb * c], axis=-1) + self.centre


def _building(
    centre: np.ndarray,
    a: float,
    b: float,
    angle: float,
    wing: tuple[float, float, float, float] | None,
    longest: float,
) -> list[_Rect]:
    """Footprint of a building: an a x b [m] block, plus for an L shape a wing (length and width
    as fractions of b and a, corner signs) that keeps the overall extent within ``longest``."""
    rects = [_Rect(centre, (a, b), angle)]
    if wing is None:
        return rects
    wing_len, wing_w = min(wing[0] * b, longest - b), wing[1] * a
    if wing_len < 5.0 or wing_w < 4.0:
        return rects
    local = np.array([wing[2] * (a - wing_w) / 2, wing[3] * (b + wing_len - 1.0) / 2])
    c, s = math.cos(angle), math.sin(angle)
    wc = centre + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    return rects + [_Rect(wc, (wing_w, wing_len + 1.0), angle)]


class _Node(NamedTuple):
    """A lawn path end: position [m], group (nodes of a group are already joined), the link
    (start [m], width [m]) drawn into a sidewalk when a path uses the node, and whether it is a
    free lawn point (a hub) that paths should pass through rather than end at."""

    xy: np.ndarray
    group: int
    stub: tuple[np.ndarray, float] | None
    hub: bool


class _Campus:
    """One generation run: the random stream, the drawing layers and the placement grids."""

    def __init__(self, cfg: CampusConfig, seed: int) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.res = cfg.resolution
        self.shape = (round(cfg.size_m[1] / self.res), round(cfg.size_m[0] / self.res))
        self.size = np.array([self.shape[1], self.shape[0]]) * self.res  # the grid's extent [m]
        self.area_ha = float(self.size.prod()) / 1e4
        self.k = max(1, round(_COARSE / self.res))
        self.cres = self.k * self.res
        self.layers = {
            n: Canvas(self.shape, self.res)
            for n in ("walk", "bld", "water", "planter", "bush", "tree", "obst", "wall", "door")
        }
        self.hw_max = cfg.path_width[1] / 2
        self.nodes: list[_Node] = []
        self.entrances: list[list[tuple[np.ndarray, np.ndarray]]] = []  # per building (node, stub)
        self.block_groups: list[int] = []
        self.segments: list[tuple[np.ndarray, np.ndarray, float]] = []  # lawn paths drawn
        self.trees: list[tuple[np.ndarray, float]] = []
        self.spurs: list[tuple[np.ndarray, np.ndarray, float]] = []  # dead ends and alleys
        self.plaza_rects: list[_Rect] = []
        self._groups = 0

    def _count(self, per_ha: float, area_ha: float | None = None) -> int:
        """Random count with mean ``per_ha * area``, rounded stochastically."""
        return int(per_ha * (self.area_ha if area_ha is None else area_ha) + self.rng.random())

    def _solo(self) -> int:
        """A fresh group id (< 0) for nodes that nothing joins yet (anchors use ids > 0)."""
        self._groups -= 1
        return self._groups

    def _u(self, r: Range) -> float:
        return float(self.rng.uniform(r[0], r[1]))

    # ---- roads -------------------------------------------------------------------------------

    def layout_roads(self) -> None:
        """East-west roads spanning the world, and north-south ones of which all but the first
        may end at a T-junction."""
        cfg, rng = self.cfg, self.rng
        reach = float(np.hypot(*self.size))
        self.roads: list[_Road] = []
        for axis in (0, 1):  # 0: east-west roads spread along y, 1: north-south spread along x
            span = self.size[1 - axis]
            n = max(1, round(span / cfg.road_spacing + rng.uniform(-0.5, 0.5)))
            for i in range(n):
                offset = span * (i + 0.5 + rng.uniform(-0.2, 0.2)) / n
                along = self.size[axis] * rng.uniform(0.4, 0.6)
                centre = np.array([along, offset] if axis == 0 else [offset, along])
                jitter = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
                d = _unit(axis * math.pi / 2 + jitter)
                sides = rng.random(2) < cfg.verge_prob
                road = _Road(
                    p0=centre - reach * d,
                    d=d,
                    length=2 * reach,
                    width=self._u(cfg.road_width),
                    curb=self._u(cfg.curb_width),
                    verge=np.where(sides, rng.uniform(*cfg.verge_width, size=2), 0.0),
                    walk=rng.uniform(*cfg.sidewalk_width, size=2),
                )
                # The first north-south road crosses every east-west one, keeping roads joined.
                if axis == 1 and i > 0 and rng.random() < cfg.t_junction_prob:
                    self._end_at_first_crossing(road)
                self.roads.append(road)
        self.junctions = [
            (i, j, *h)
            for i, j in combinations(range(len(self.roads)), 2)
            if (h := self._hit(self.roads[i], self.roads[j]))
        ]

    def _end_at_first_crossing(self, road: _Road) -> None:
        """Cut ``road`` to run from one world edge to the first road it meets (a T-junction)."""
        hits = [h[0] for h in (self._hit(road, r) for r in self.roads) if h]
        if not hits:
            return
        if self.rng.random() < 0.5:
            road.length = min(hits)
        else:
            road.p0 = road.at(max(hits), 0.0)
            road.length -= max(hits)

    @staticmethod
    def _hit(a: _Road, b: _Road) -> tuple[float, float, float] | None:
        """Where the centre lines of a and b cross: (u on a, u on b, |sin angle|), or None."""
        det = a.d[0] * -b.d[1] + b.d[0] * a.d[1]
        if abs(det) < 1e-6:
            return None
        s, t = np.linalg.solve(np.stack([a.d, -b.d], axis=1), b.p0 - a.p0)
        eps = 1e-6
        if -eps <= s <= a.length + eps and -eps <= t <= b.length + eps:
            return float(s), float(t), abs(det)
        return None

    def _grid(self, pts: np.ndarray, pad: float):
        """Slices and cell-centre x (1, w), y (h, 1) [m] of the cells within ``pad`` of pts."""
        lo = np.floor((pts.min(axis=0) - pad) / self.res).astype(int)
        hi = np.ceil((pts.max(axis=0) + pad) / self.res).astype(int)
        c0, r0 = max(lo[0], 0), max(lo[1], 0)
        c1, r1 = min(hi[0], self.shape[1]), min(hi[1], self.shape[0])
        if c1 <= c0 or r1 <= r0:
            return None
        xs = (np.arange(c0, c1) + 0.5) * self.res
        ys = (np.arange(r0, r1) + 0.5) * self.res
        return (slice(r0, r1), slice(c0, c1)), xs[None, :], ys[:, None]

    @staticmethod
    def _frame(r: _Road, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx, dy = x - r.p0[0], y - r.p0[1]
        return dx * r.d[0] + dy * r.d[1], dy * r.d[0] - dx * r.d[1]

    def road_layer(self) -> None:
        """Code every cell by the road band it lies in: road, curb, verge, sidewalk or none."""
        self.codes = np.zeros(self.shape, dtype=np.uint8)
        for r in self.roads:
            ends = np.stack([r.p0, r.at(r.length, 0.0)])
            g = self._grid(ends, max(r.outer(0), r.outer(1)))
            if g is None:
                continue
            sl, x, y = g
            u, v = self._frame(r, x, y)
            e = np.abs(v) - r.width / 2
            left = v >= 0
            verge = np.where(left, r.verge[0], r.verge[1])
            walk = np.where(left, r.walk[0], r.walk[1])
            code = np.select(
                [e < 0, e < r.curb, e < r.curb + verge, e < r.curb + verge + walk],
                [_ROAD, _CURB, _VERGE, _WALK],
                0,
            ).astype(np.uint8)
            code[(u < 0) | (u > r.length)] = 0
            np.maximum(self.codes[sl], code, out=self.codes[sl])

    def _crosswalk(self, r: _Road, uc: float, width: float) -> None:
        """A crosswalk across r at ``uc``; its curb cells become the ramp, its verge a sidewalk."""
        vmax = r.width / 2 + r.curb + r.verge.max()
        corners = r.at(uc + np.array([-1, 1, 1, -1]) * width / 2, np.array([-1, -1, 1, 1]) * vmax)
        g = self._grid(corners, self.res)
        if g is None:
            return
        sl, x, y = g
        u, v = self._frame(r, x, y)
        e = np.abs(v) - r.width / 2
        strip = (np.abs(u - uc) <= width / 2) & (e < r.curb + np.where(v >= 0, *r.verge))
        sub = self.codes[sl]
        sub[strip & (sub >= _CURB)] = _XWALK
        sub[strip & (sub == _VERGE)] = _WALK

    def _span(self, r: _Road) -> tuple[float, float]:
        """Interval of u along r whose centre-line point lies inside the world [m]."""
        lo, hi = 0.0, r.length
        for k in (0, 1):
            if abs(r.d[k]) < 1e-9:
                continue
            a, b = sorted(((0.0 - r.p0[k]) / r.d[k], (self.size[k] - r.p0[k]) / r.d[k]))
            lo, hi = max(lo, a), min(hi, b)
        return lo, hi

    def crosswalks(self) -> None:
        """Crosswalks on every arm at junctions and mid-block; paths lead to mid-block ones."""
        cfg, rng = self.cfg, self.rng
        cuts: list[list[float]] = [[] for _ in self.roads]
        for i, j, ui, uj, sin in self.junctions:
            cuts[i].append(ui)
            cuts[j].append(uj)
            for a, b, ua in ((i, j, ui), (j, i, uj)):
                ra, rb = self.roads[a], self.roads[b]
                cot = math.sqrt(max(1.0 - sin * sin, 0.0)) / sin
                width = self._u(cfg.crosswalk_width)
                near = (rb.width / 2 + rb.curb + 1.0) / sin + ra.width / 2 * cot
                for sgn in (-1.0, 1.0):
                    uc = ua + sgn * (near + width / 2)
                    lo, hi = self._span(ra)
                    if ra.length >= uc + width / 2 and uc - width / 2 >= 0 and lo <= uc <= hi:
                        self._crosswalk(ra, uc, width)
        self.anchor_u: list[list[float]] = []
        for r, cut in zip(self.roads, cuts, strict=True):
            lo, hi = self._span(r)
            lo, hi = lo + 8.0, hi - 8.0
            free, start = [], lo
            for c in sorted(cut):
                if c - 20.0 > start:
                    free.append((start, c - 20.0))
                start = max(start, c + 20.0)
            if hi > start:
                free.append((start, hi))
            mid = []
            if not cut and free:  # no junction: make sure the road can be crossed somewhere
                a, b = max(free, key=lambda ab: ab[1] - ab[0])
                uc = rng.uniform(a, b)
                self._crosswalk(r, uc, self._u(cfg.crosswalk_width))
                mid.append(uc)
            for a, b in free:
                n = int((b - a) / cfg.crosswalk_spacing + rng.random())
                for k in range(n):
                    uc = a + (b - a) * (k + 0.5 + rng.uniform(-0.2, 0.2)) / n
                    self._crosswalk(r, uc, self._u(cfg.crosswalk_width))
                    mid.append(uc)
            u = lo + rng.uniform(0, 20)
            while u < hi:
                mid.append(u)
                u += rng.uniform(25, 45)
            self.anchor_u.append(mid)

    def anchors(self) -> None:
        """Path nodes on the lawn beside roadside sidewalks, with stubs into the sidewalk.

        An anchor's group is the connected piece of roadside sidewalk (crosswalks aside) that
        its stub reaches: that sidewalk already joins the anchors of one block.
        """
        label, _ = ndimage.label(_block_any(self.codes == _WALK, self.k))
        for r, us in zip(self.roads, self.anchor_u, strict=True):
            for u in us:
                for side, sgn in ((0, 1.0), (1, -1.0)):
                    outer = r.outer(side)
                    node = r.at(u, sgn * (outer + self.hw_max + 0.5))
                    start = r.at(u, sgn * (outer - r.walk[side] / 2))
                    row, col = np.floor(start[::-1] / self.cres).astype(int)
                    inside = 0 <= row < label.shape[0] and 0 <= col < label.shape[1]
                    if not inside or label[row, col] == 0:
                        continue
                    stub = (start, self._u(self.cfg.path_width))
                    self.nodes.append(_Node(node, int(label[row, col]), stub, False))

    # ---- placement ---------------------------------------------------------------------------

    def _cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coarse (row, col) of points (N, 2), clipped to the grid, and whether each point
        lies inside the world."""
        rc = np.floor(pts[:, ::-1] / self.cres).astype(int)
        ok = (pts >= 0).all(axis=1) & (pts < self.size).all(axis=1)
        h, w = self.occ.shape
        return rc[:, 0].clip(0, h - 1), rc[:, 1].clip(0, w - 1), ok

    def _fits(self, rects: list[_Rect], margin: float) -> bool:
        """Whether the rectangles grown by ``margin`` [m] miss everything placed; shapes may
        overhang the world's edge."""
        for step in (4.0, 1.0):  # a sparse look rejects most candidates cheaply
            for rect in rects:
                r, c, inside = self._cells(rect.grown(margin).points(step))
                if self.occ[r[inside], c[inside]].any():
                    return False
        return True

    def _occupy(self, rects: list[_Rect], margin: float) -> None:
        """Mark the rectangles grown by ``margin`` [m] as taken on the placement grid."""
        for rect in rects:
            r, c, inside = self._cells(rect.grown(margin).points(self.cres / 2))
            self.occ[r[inside], c[inside]] = True

    def _random_point(self) -> np.ndarray:
        return self.rng.random(2) * self.size

    def buildings(self) -> None:
        """Rectangles and L shapes ringed by a sidewalk apron, with candidate entrances."""
        cfg, rng = self.cfg, self.rng
        self.occ = _block_any(self.codes != 0, self.k)
        self.blocks: list[tuple[list[_Rect], float]] = []
        target = self._count(cfg.building_density)
        lo, hi = cfg.building_size
        for _ in range(40 * target):
            if len(self.blocks) == target:
                break
            a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
            angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
            centre = self._random_point()
            wing = rng.uniform(0.4, 0.9), rng.uniform(0.3, 0.5), *rng.choice([-1.0, 1.0], size=2)
            ell = rng.random() < cfg.l_shape_prob
            apron = self._u(cfg.apron_width)
            gap = rng.uniform(2.0, 5.0)
            for shrink in (1.0, 0.8, 0.64):  # smaller variants of a shape that does not fit
                sa, sb = max(lo, a * shrink), max(lo, b * shrink)
                rects = _building(centre, sa, sb, angle, wing if ell else None, hi)
                if self._fits(rects, apron + gap):
                    break
            else:
                continue
            self._occupy(rects, apron)
            self.blocks.append((rects, apron))
            self.block_groups.append(self._solo())
            doors = []
            for rect in rects:
                c, s = math.cos(rect.angle), math.sin(rect.angle)
                ax, ay = np.array([c, s]), np.array([-s, c])  # the rectangle's own axes
                lx, ly = rect.size
                for out, half, along, side_len in (
                    (ax, lx / 2, ay, ly),
                    (-ax, lx / 2, ay, ly),
                    (ay, ly / 2, ax, lx),
                    (-ay, ly / 2, ax, lx),
                ):
                    foot = rect.centre + out * half + along * rng.uniform(-0.3, 0.3) * side_len
                    doors.append((foot + out * (apron + self.hw_max + 0.5), foot + out * apron / 2))
            self.entrances.append(doors)

    def plazas(self) -> None:
        """Paved squares in front of buildings or free on the lawn; round ones get a planter."""
        cfg, rng = self.cfg, self.rng
        self.paved: list[tuple[str, object]] = []
        target = self._count(cfg.plaza_density)
        placed = 0
        for _ in range(40 * target):
            if placed == target:
                break
            depth, width = self._u(cfg.plaza_size), self._u(cfg.plaza_size)
            if self.blocks and rng.random() < 0.5:
                b = int(rng.integers(len(self.blocks)))
                node, foot = self.entrances[b][int(rng.integers(len(self.entrances[b])))]
                out = (node - foot) / np.linalg.norm(node - foot)
                rim = foot + out * self.blocks[b][1] / 2  # the apron's outer edge
                angle = math.atan2(out[1], out[0])
                draw = _Rect(rim + out * (depth / 2 - 0.5), (depth + 1.0, width), angle)
                check = _Rect(rim + out * (depth / 2 + 1.0), (max(depth - 2.0, 0.5), width), angle)
                if not self._fits([check], 0.5):
                    continue
                group = self.block_groups[b]
                self.paved.append(("rect", draw))
                self.plaza_rects.append(_Rect(check.centre, check.size, angle))
                self.nodes.append(_Node(rim + out * depth / 2, group, None, False))
            else:
                centre = self._random_point()
                angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
                draw = _Rect(centre, (depth, width), angle)
                if not self._fits([draw], 1.0):
                    continue
                group = self._solo()
                if rng.random() < 0.4:
                    radius = min(depth, width) / 2
                    self.paved.append(("disc", (centre, radius)))
                    if rng.random() < 0.6:
                        pr = rng.uniform(0.12, 0.22) * 2 * radius
                        self.paved.append(("planter", (centre, pr)))
                        self.trees.append((centre, min(self._u(cfg.tree_radius), pr - 0.2)))
                else:
                    self.paved.append(("rect", draw))
                    self.plaza_rects.append(draw)
                self.nodes.append(_Node(centre, group, None, False))
            self._occupy([draw], 0.5)
            placed += 1

    def halls(self) -> None:
        """Wide indoor-like halls: a paved 15-30 m rectangle walled 0.3 m thick with 2-3
        doorways (lawn paths that cross a wall open it too) and a grid of columns inside."""
        cfg, rng = self.cfg, self.rng
        target = self._count(cfg.hall_density)
        placed = 0
        for _ in range(40 * target):
            if placed == target:
                break
            angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
            rect = _Rect(self._random_point(), tuple(rng.uniform(15.0, 30.0, 2)), angle)
            if not self._fits([rect], 1.5):
                continue
            placed += 1
            self._occupy([rect], 1.0)
            self.paved.append(("rect", rect))
            self.nodes.append(_Node(rect.centre, self._solo(), None, False))
            corners = rect.polygon()  # counter-clockwise
            doors = set(rng.choice(4, size=int(rng.integers(2, 4)), replace=False).tolist())
            for k in range(4):
                p0, p1 = corners[k], corners[(k + 1) % 4]
                d = p1 - p0
                n = float(np.linalg.norm(d))
                inward = np.array([-d[1], d[0]]) / n
                p0, p1 = p0 + inward * 0.2, p1 + inward * 0.2
                if k in doors:
                    w = rng.uniform(1.5, 3.0)
                    s0 = rng.uniform(2.0, n - 2.0 - w)
                    self.layers["wall"].segment(p0, p0 + d * s0 / n, 0.3, False)
                    self.layers["wall"].segment(p0 + d * (s0 + w) / n, p1, 0.3, False)
                else:
                    self.layers["wall"].segment(p0, p1, 0.3, False)
            step = rng.uniform(5.0, 8.0)
            c, s = math.cos(angle), math.sin(angle)
            ax, ay = np.array([c, s]), np.array([-s, c])
            rad = rng.uniform(0.2, 0.3)
            na, nb = (int((rect.size[i] - 3.0) / step) for i in (0, 1))
            for i in range(na):
                for j in range(nb):
                    la, lb = (i - (na - 1) / 2) * step, (j - (nb - 1) / 2) * step
                    if abs(la) < 1e-6 and abs(lb) < 1e-6:
                        continue  # keep the hall's path node free
                    self.layers["obst"].disc(rect.centre + la * ax + lb * ay, rad)

    def pond(self) -> None:
        """At most one elliptical pond on open lawn."""
        cfg, rng = self.cfg, self.rng
        self.pond_poly = None
        if rng.random() >= cfg.pond_prob:
            return
        for _ in range(60):
            a, b = self._u(cfg.pond_size) / 2, self._u(cfg.pond_size) / 2
            angle = rng.uniform(0, math.pi)
            box = _Rect(self._random_point(), (2 * a, 2 * b), angle)
            if not self._fits([box], 3.0):
                continue
            t = np.linspace(0, 2 * math.pi, 48, endpoint=False)
            wobble = 1.0 + 0.08 * np.sin(3 * t + rng.uniform(0, 2 * math.pi))
            local = np.stack([a * np.cos(t), b * np.sin(t)], axis=-1) * wobble[:, None]
            c, s = math.cos(angle), math.sin(angle)
            self.pond_poly = box.centre + _turn(local, c, s)
            self._occupy([box], 1.0)
            return

    # ---- paths -------------------------------------------------------------------------------

    def clearance(self) -> None:
        """Draw the fixed layers and the distance [m] on the coarse grid to anything a path must
        avoid: roads, curbs, crosswalks, buildings, water and the world's edge."""
        lay = self.layers
        for rects, apron in self.blocks:
            for rect in rects:
                lay["walk"].polygon(rect.grown(apron).polygon())
                lay["bld"].polygon(rect.polygon())
        for kind, shape in self.paved:
            if kind == "rect":
                lay["walk"].polygon(shape.polygon())
            else:
                lay["walk" if kind == "disc" else "planter"].disc(*shape)
        if self.pond_poly is not None:
            lay["water"].polygon(self.pond_poly)
        self.bld = lay["bld"].mask()
        self.water = lay["water"].mask()
        blocked = _block_any((self.codes >= _CURB) | self.bld | self.water, self.k)
        free = np.pad(~blocked, 1, constant_values=False)
        self.dist = ndimage.distance_transform_edt(free)[1:-1, 1:-1] * self.cres

    def _clear(self, p: np.ndarray, q: np.ndarray, hw: np.ndarray) -> np.ndarray:
        """Whether segments p[i]-q[i] (E, 2) keep ``hw[i]`` [m] clear of blocked cells; (E,)."""
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        n = int(np.linalg.norm(q - p, axis=1).max() / (self.cres / 2)) + 2
        t = np.linspace(0.0, 1.0, n)
        pts = p[:, None, :] + t[None, :, None] * (q - p)[:, None, :]
        r, c, inside = self._cells(pts.reshape(-1, 2))
        d = np.where(inside, self.dist[r, c], 0.0).reshape(len(p), n)
        return (d >= hw[:, None]).all(axis=1)

    def _node_ok(self, xy: np.ndarray) -> bool:
        """Whether a path may end at ``xy``: inside the world, off road bands, with clearance."""
        r, c, inside = self._cells(xy[None])
        if not inside[0]:
            return False
        row, col = np.floor(xy[::-1] / self.res).astype(int)
        return self.codes[row, col] == 0 and self.dist[r[0], c[0]] >= self.hw_max

    def paths(self) -> None:
        """A spanning tree of lawn paths over nodes, plus loops, dog-legs and dead ends."""
        cfg, rng = self.cfg, self.rng
        for b, doors in enumerate(self.entrances):
            for node, stub in doors:
                self.nodes.append(
                    _Node(node, self.block_groups[b], (stub, self._u(cfg.path_width)), False)
                )
        for _ in range(self._count(cfg.hub_density)):
            self.nodes.append(_Node(self._random_point(), self._solo(), None, True))
        nodes = [nd for nd in self.nodes if self._node_ok(nd.xy)]
        if len(nodes) < 2:
            return
        xy = np.stack([nd.xy for nd in nodes])
        group = np.array([nd.group for nd in nodes])
        hub = np.array([nd.hub for nd in nodes])
        i, j = np.triu_indices(len(nodes), 1)
        length = np.linalg.norm(xy[j] - xy[i], axis=1)
        cand = (length >= 2.0) & (length <= cfg.max_path_length) & (group[i] != group[j])
        i, j, length = i[cand], j[cand], length[cand]
        width = rng.uniform(*cfg.path_width, size=len(i))
        ok = self._clear(xy[i], xy[j], width / 2)
        i, j, length, width = i[ok], j[ok], length[ok], width[ok]
        weight = length * rng.uniform(0.8, 1.25, size=len(i))
        vi, vj = [], []
        for g in np.unique(group):
            members = np.flatnonzero(group == g)
            vi.extend(members[:-1])
            vj.extend(members[1:])
        n = len(nodes)
        graph = coo_matrix(
            (np.r_[weight, np.full(len(vi), 1e-6)], (np.r_[i, vi], np.r_[j, vj])), shape=(n, n)
        )
        tree = minimum_spanning_tree(graph.tocsr()).tocoo()
        in_tree = set(zip(tree.row.tolist(), tree.col.tolist(), strict=True))
        chosen = [e for e in range(len(i)) if (i[e], j[e]) in in_tree or (j[e], i[e]) in in_tree]
        taken = set(chosen)
        heading: dict[int, list[float]] = {}

        def add(e: int) -> None:
            a, b = xy[i[e]], xy[j[e]]
            heading.setdefault(int(i[e]), []).append(math.atan2(*(b - a)[::-1]))
            heading.setdefault(int(j[e]), []).append(math.atan2(*(a - b)[::-1]))

        for e in chosen:
            add(e)
        for k in np.flatnonzero(hub):  # carry paths on through hubs that the tree left as leaves
            if len(heading.get(int(k), [])) != 1:
                continue
            best = None
            for e in np.flatnonzero((i == k) | (j == k)):
                if e in taken:
                    continue
                other = xy[j[e]] if i[e] == k else xy[i[e]]
                x = math.atan2(*(other - xy[k])[::-1])
                if _angle_gap(heading[int(k)], x) >= math.radians(100):
                    if best is None or length[e] < length[best]:
                        best = int(e)
            if best is not None:
                chosen.append(best)
                taken.add(best)
                add(best)
        spare = np.flatnonzero(length <= 0.6 * cfg.max_path_length)
        for e in rng.permutation(spare):
            if e in taken or rng.random() >= cfg.loop_prob:
                continue
            a, b = xy[i[e]], xy[j[e]]
            ang = {int(i[e]): math.atan2(*(b - a)[::-1]), int(j[e]): math.atan2(*(a - b)[::-1])}
            if all(_angle_gap(heading.get(k, []), x) >= math.radians(35) for k, x in ang.items()):
                chosen.append(int(e))
                add(int(e))
        for e in chosen:
            self._lay(xy[i[e]], xy[j[e]], float(width[e]))
        for k in heading:
            if nodes[k].stub is not None:
                self.segments.append((nodes[k].stub[0], nodes[k].xy, nodes[k].stub[1]))
        self._dead_ends()

    def _lay(self, a: np.ndarray, b: np.ndarray, width: float) -> None:
        """Add path a-b, sometimes as two axis-aligned legs when both legs are clear."""
        d = b - a
        if self.rng.random() < self.cfg.dogleg_prob and np.abs(d).min() >= 4.0:
            corner = np.array([b[0], a[1]]) if self.rng.random() < 0.5 else np.array([a[0], b[1]])
            hw = np.full(2, width / 2)
            if self._clear(np.stack([a, corner]), np.stack([corner, b]), hw).all():
                self.segments += [(a, corner, width), (corner, b, width)]
                return
        self.segments.append((a, b, width))

    def _dead_ends(self) -> None:
        """Short spurs off existing paths that lead nowhere."""
        rng = self.rng
        if not self.segments:
            return
        for _ in range(self._count(self.cfg.dead_end_density)):
            a, b, width = self.segments[int(rng.integers(len(self.segments)))]
            d = b - a
            if np.linalg.norm(d) < 1.0:
                continue
            base = a + rng.uniform(0.25, 0.75) * d
            ang = (
                math.atan2(d[1], d[0])
                + rng.choice([-1, 1]) * (math.pi / 2)
                + rng.uniform(-0.6, 0.6)
            )
            end = base + _unit(ang) * rng.uniform(4.0, 12.0)
            w = self._u(self.cfg.path_width)
            if self._clear(base[None], end[None], np.array([w / 2]))[0]:
                self.segments.append((base, end, w))
                self.spurs.append((base, end, w))

    def alleys(self) -> None:
        """Dead-end alleys: 2-4 m wide walled strips leading out from a building's apron, so
        that walking in, the alley runs into the building wall."""
        cfg, rng = self.cfg, self.rng
        self.n_lawn_segments = len(self.segments)
        if not self.entrances:
            return
        target, placed = self._count(cfg.alley_density), 0
        for _ in range(20 * target):
            if placed == target:
                break
            b = int(rng.integers(len(self.entrances)))
            node, foot = self.entrances[b][int(rng.integers(len(self.entrances[b])))]
            out = (node - foot) / np.linalg.norm(node - foot)
            w = rng.uniform(2.0, 4.0)
            length = rng.uniform(6.0, 16.0)
            for shrink in (1.0, 0.6, 0.35):  # shorter variants of an alley that does not fit
                end = node + out * length * shrink
                strip = _Rect((node + end) / 2, (length * shrink, w), math.atan2(*out[::-1]))
                if (
                    self._clear(node[None], end[None], np.array([w / 2 + 0.3]))[0]
                    and self._fits([strip], 0.5)
                    and not self._near_paths(node, end, w / 2 + 0.3)
                ):
                    break
            else:
                continue
            self._occupy([strip], 0.5)
            placed += 1
            rim = foot + out * self.blocks[b][1] / 2
            self.segments.append((foot, end, w))
            self.spurs.append((rim, end, w))
            side = np.array([-out[1], out[0]]) * (w / 2 - 0.15)
            for sgn in (-1.0, 1.0):
                self.layers["wall"].segment(rim + sgn * side, end + sgn * side, 0.3, False)

    def _near_paths(self, p: np.ndarray, q: np.ndarray, margin: float) -> bool:
        """Whether segment p-q comes within ``margin`` [m] of the band of any lawn path."""
        if not self.segments:
            return False
        n = int(np.linalg.norm(q - p) / 0.5) + 2
        pts = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)  # (n, 2)
        a = np.stack([s[0] for s in self.segments])  # (S, 2)
        d = np.stack([s[1] for s in self.segments]) - a
        hw = np.array([s[2] for s in self.segments]) / 2
        t = ((pts[:, None, :] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)
        foot = a + t.clip(0.0, 1.0)[..., None] * d  # (n, S, 2)
        gap = np.linalg.norm(pts[:, None, :] - foot, axis=-1) - hw
        return bool((gap < margin).any())

    # ---- composition -------------------------------------------------------------------------

    def compose(self) -> np.ndarray:
        """Paint the layers into classes (H, W); vegetation only ever replaces grass."""
        walk = self.layers["walk"]
        for a, b, w in self.segments:
            walk.segment(a, b, w)
        cls = np.full(self.shape, int(Cls.GRASS), dtype=np.uint8)
        cls[self.water] = Cls.WATER
        cls[walk.mask()] = Cls.SIDEWALK
        cls[self.layers["planter"].mask()] = Cls.GRASS
        for code, c in ((_WALK, Cls.SIDEWALK), (_CURB, Cls.CURB), (_ROAD, Cls.ROAD)):
            cls[self.codes == code] = c
        cls[self.codes == _XWALK] = Cls.CROSSWALK
        cls[self.bld] = Cls.BUILDING
        self._vegetation(cls)
        grass = cls == Cls.GRASS
        cls[self.layers["bush"].mask() & grass] = Cls.BUSH
        cls[self.layers["tree"].mask() & grass] = Cls.TREE
        return cls

    def street_furniture(self, cls: np.ndarray) -> None:
        """Paint near obstacles into ``cls`` (H, W), over sidewalk cells only: bollards, benches,
        parked cars and bikes, fences across dead ends, construction barriers and the walls and
        columns of halls and alleys (walls open where a lawn path crosses them)."""
        cfg, rng = self.cfg, self.rng
        obst = self.layers["obst"]
        lawn = self.segments[: getattr(self, "n_lawn_segments", len(self.segments))]
        plazas = self.plaza_rects

        def frame(rect: _Rect):
            c, s = math.cos(rect.angle), math.sin(rect.angle)
            ax, ay = np.array([c, s]), np.array([-s, c])
            return lambda la, lb: rect.centre + la * ax + lb * ay

        for _ in range(self._count(cfg.bollard_row_density)):
            step = rng.uniform(1.5, 2.0)
            rad = rng.uniform(0.1, 0.15)
            if plazas and rng.random() < 0.4:  # across one edge of a plaza
                rect = plazas[int(rng.integers(len(plazas)))]
                at = frame(rect)
                i = int(rng.integers(2))
                half = rect.size[i] / 2 - 0.5
                edge = rng.choice([-1.0, 1.0]) * (rect.size[1 - i] / 2 - 0.5)
                for t in np.arange(-half, half + 1e-9, step):
                    obst.disc(at(t, edge) if i == 0 else at(edge, t), rad)
            elif self.roads:  # along the road side of a roadside sidewalk
                r = self.roads[int(rng.integers(len(self.roads)))]
                side = int(rng.integers(2))
                lo, hi = self._span(r)
                u0 = rng.uniform(lo, hi)
                v = (r.width / 2 + r.curb + r.verge[side] + 0.35) * (1.0 if side == 0 else -1.0)
                for k in range(int(rng.integers(4, 11))):
                    obst.disc(r.at(u0 + k * step, v), rad)

        for _ in range(self._count(cfg.bench_density)):
            if lawn and (not plazas or rng.random() < 0.65):  # beside a lawn path
                a, b, w = lawn[int(rng.integers(len(lawn)))]
                d = b - a
                n = float(np.linalg.norm(d))
                if n < 2.0:
                    continue
                nrm = np.array([-d[1], d[0]]) / n
                off = rng.choice([-1.0, 1.0]) * (w / 2 - 0.25)
                centre = a + rng.uniform(0.5, n - 0.5) * d / n + off * nrm
                obst.polygon(rectangle_polygon(centre, (1.8, 0.5), math.atan2(d[1], d[0])))
            elif plazas:
                rect = plazas[int(rng.integers(len(plazas)))]
                la, lb = (rng.uniform(-0.35, 0.35) * s for s in rect.size)
                ang = rect.angle + int(rng.integers(2)) * math.pi / 2
                obst.polygon(rectangle_polygon(frame(rect)(la, lb), (1.8, 0.5), ang))

        for rect in plazas:
            at = frame(rect)
            edge = rng.choice([-1.0, 1.0])  # cars park along this edge, bikes along the other
            if rng.random() < cfg.parking_prob:  # a row of cars parked across one long edge
                n = min(int(rng.integers(1, 5)), int((rect.size[0] - 1.0) / 2.6))
                lb = edge * (rect.size[1] / 2 - 2.55)
                la0 = rng.uniform(
                    -rect.size[0] / 2 + 1.5, rect.size[0] / 2 - 1.5 - 2.6 * max(n - 1, 0)
                )
                for k in range(n):
                    poly = rectangle_polygon(at(la0 + 2.6 * k, lb), (1.8, 4.5), rect.angle)
                    obst.polygon(poly)
            if rng.random() < cfg.bike_rack_prob:  # bikes side by side in a rack
                n = int(rng.integers(3, 9))
                la = rng.uniform(-0.45, 0.45 - 0.8 * n / rect.size[0]) * rect.size[0]
                lb = -edge * (rect.size[1] / 2 - 1.6)
                for k in range(n):
                    poly = rectangle_polygon(at(la + 0.8 * k, lb), (0.6, 1.8), rect.angle)
                    obst.polygon(poly)

        for a, b, w in self.spurs:  # a fence or wall across the end of a dead end, or partway
            if rng.random() >= cfg.fence_prob:
                continue
            d = b - a
            n = float(np.linalg.norm(d))
            t = 1.0 if rng.random() < 0.5 else rng.uniform(0.5, 0.9)
            p = a + d * max(t - 0.4 / n, 0.0)
            nrm = np.array([-d[1], d[0]]) / n
            obst.segment(
                p - nrm * (w / 2 + 0.3), p + nrm * (w / 2 + 0.3), rng.uniform(0.1, 0.3), False
            )

        for _ in range(self._count(cfg.barrier_density)):
            closed = False  # only a dead end may be closed off completely
            if self.spurs and rng.random() < 0.25:
                a, b, w = self.spurs[int(rng.integers(len(self.spurs)))]
                closed = rng.random() < 0.5
            elif lawn and rng.random() < 0.7:
                a, b, w = lawn[int(rng.integers(len(lawn)))]
            elif self.roads:
                r = self.roads[int(rng.integers(len(self.roads)))]
                side = int(rng.integers(2))
                lo, hi = self._span(r)
                u = rng.uniform(lo, hi)
                v = (r.outer(side) - r.walk[side] / 2) * (1.0 if side == 0 else -1.0)
                a, b, w = r.at(u - 1.0, v), r.at(u + 1.0, v), float(r.walk[side])
            else:
                continue
            d = b - a
            n = float(np.linalg.norm(d))
            if n < 1.0:
                continue
            nrm = np.array([-d[1], d[0]]) / n
            length = rng.uniform(2.0, 4.0)
            side = rng.choice([-1.0, 1.0])
            start = -side * (w / 2 + 0.3)  # from one edge of the walkway across it
            reach = length if closed else min(length, w + 0.3 - rng.uniform(0.9, 1.5))
            if reach <= 0.3:
                continue
            p = a + d * rng.uniform(0.2, 0.8)
            obst.segment(p + nrm * start, p + nrm * (start + side * reach), 0.3, False)

        door = self.layers["door"]
        for a, b, w in lawn:
            door.segment(a, b, w)
        solid = obst.mask() | (self.layers["wall"].mask() & ~door.mask())
        cls[solid & (cls == Cls.SIDEWALK)] = Cls.OBSTACLE

    def _vegetation(self, cls: np.ndarray) -> None:
        """Draw trees and bushes on their layers; ``cls`` (H, W) says where the lawn is."""
        self._road_trees()
        self._path_greenery()
        self._building_hedges()
        self._lawn_greenery(cls)
        for p, rad in self.trees:
            self.layers["tree"].disc(p, rad)

    def _road_trees(self) -> None:
        """Rows of trees in the verges, or on the lawn just behind the roadside sidewalk."""
        cfg, rng = self.cfg, self.rng
        for r in self.roads:
            lo, hi = self._span(r)
            for side, sgn in ((0, 1.0), (1, -1.0)):
                u = lo + rng.uniform(0, 10)
                while u < hi:
                    rad = self._u(cfg.tree_radius)
                    if r.verge[side] > 0:
                        rad = min(rad, r.verge[side] / 2)
                        v = r.width / 2 + r.curb + r.verge[side] / 2
                        self.trees.append((r.at(u, sgn * v), rad))
                    elif rng.random() < 0.5:
                        v = r.outer(side) + rad + rng.uniform(0.1, 1.0)
                        self.trees.append((r.at(u, sgn * v), rad))
                    u += rng.uniform(7, 14)

    def _path_greenery(self) -> None:
        """Trees right beside lawn paths (they hide what lies beyond) and hedges along them."""
        cfg, rng = self.cfg, self.rng
        for a, b, w in self.segments:
            d = b - a
            n = float(np.linalg.norm(d))
            if n < 1.0:
                continue
            d, nrm = d / n, np.array([-d[1], d[0]]) / n
            s = rng.uniform(2, 8)
            while s < n:
                if rng.random() < cfg.path_tree_prob:
                    rad = self._u(cfg.tree_radius)
                    off = w / 2 + rad + rng.uniform(0.05, 0.8)
                    self.trees.append((a + s * d + rng.choice([-1, 1]) * off * nrm, rad))
                s += rng.uniform(6, 14)
            if rng.random() < cfg.hedge_prob:
                th = rng.uniform(0.6, 1.2)
                off = rng.choice([-1, 1]) * (w / 2 + rng.uniform(0.2, 0.6) + th / 2) * nrm
                t0 = rng.uniform(0.0, 0.4)
                t1 = min(t0 + rng.uniform(0.3, 0.6), 1.0)
                self.layers["bush"].segment(a + t0 * n * d + off, a + t1 * n * d + off, th, False)

    def _building_hedges(self) -> None:
        """Hedges along some building sides, just outside the apron."""
        cfg, rng = self.cfg, self.rng
        for rects, apron in self.blocks:
            for rect in rects:
                corners = rect.polygon()  # counter-clockwise
                for k in range(4):
                    if rng.random() >= cfg.hedge_prob:
                        continue
                    d = corners[(k + 1) % 4] - corners[k]
                    out = np.array([d[1], -d[0]]) / np.linalg.norm(d)
                    th = rng.uniform(0.6, 1.2)
                    off = out * (apron + rng.uniform(0.2, 0.5) + th / 2)
                    t0 = rng.uniform(0.0, 0.4)
                    t1 = t0 + rng.uniform(0.3, 0.6)
                    p0, p1 = corners[k] + t0 * d + off, corners[k] + t1 * d + off
                    self.layers["bush"].segment(p0, p1, th, False)

    def _lawn_greenery(self, cls: np.ndarray) -> None:
        """Lawn trees, half of them in groves, and bush patches of a few overlapping discs."""
        cfg, rng = self.cfg, self.rng
        grass = np.flatnonzero(cls == Cls.GRASS)
        if len(grass) == 0:
            return
        lawn_ha = len(grass) * self.res**2 / 1e4

        def lawn_points(n: int) -> np.ndarray:
            idx = grass[rng.integers(len(grass), size=n)]
            rc = np.stack(np.unravel_index(idx, self.shape), axis=-1) + rng.random((n, 2))
            return rc[:, ::-1] * self.res

        n_trees = self._count(cfg.tree_density, lawn_ha)
        groves = lawn_points(max(1, n_trees // 8))
        members = groves[rng.integers(len(groves), size=n_trees // 2)]
        members = members + rng.normal(0.0, 5.0, size=members.shape)
        for p in np.concatenate([lawn_points(n_trees - n_trees // 2), members]):
            self.trees.append((p, self._u(cfg.tree_radius)))
        for p in lawn_points(self._count(cfg.bush_density, lawn_ha)):
            for _ in range(int(rng.integers(1, 4))):
                self.layers["bush"].disc(p + rng.uniform(-1.0, 1.0, size=2), rng.uniform(0.4, 1.3))


def generate_campus(cfg: CampusConfig, seed: int) -> SemanticMap:
    """A random university campus as a SemanticMap (origin (0, 0)), deterministic in ``seed``."""
    campus = _Campus(cfg, seed)
    campus.layout_roads()
    campus.road_layer()
    campus.crosswalks()
    campus.anchors()
    campus.buildings()
    campus.plazas()
    campus.halls()
    campus.pond()
    campus.clearance()
    campus.paths()
    campus.alleys()
    cls = campus.compose()
    campus.street_furniture(cls)
    return SemanticMap(cls, cfg.resolution, (0.0, 0.0), f"campus-{seed}")
