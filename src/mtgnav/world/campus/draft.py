"""What every stage of one campus's generation shares: its random stream, its grid and the
boolean layers shapes are drawn on (``Draft``), and the two coarse grids that later stages ask
where there is room (``Placement``) and how far a path keeps from what it must avoid
(``Clearance``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtgnav.world.campus.config import CampusConfig, Range
from mtgnav.world.campus.shapes import Canvas, Rect, Road

COARSE = 0.5  # cell size of the placement and clearance grids [m]
# Codes of the road layer; a larger code wins where the bands of two roads overlap.
VERGE, WALK, CURB, ROAD, XWALK = 1, 2, 3, 4, 5
# The layers shapes are drawn on, composed into classes at the end.
LAYERS = ("walk", "bld", "water", "planter", "bush", "tree", "obst", "wall", "door")


class Draft:
    """One generation run's random stream (every stage draws from it in turn, so the stage
    order is part of the result), grid, drawing layers and the ids of path-node groups."""

    def __init__(self, cfg: CampusConfig, seed: int) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.res = cfg.resolution
        self.shape = (round(cfg.size_m[1] / self.res), round(cfg.size_m[0] / self.res))
        self.size = np.array([self.shape[1], self.shape[0]]) * self.res  # the grid's extent [m]
        self.area_ha = float(self.size.prod()) / 1e4
        self.k = max(1, round(COARSE / self.res))
        self.cres = self.k * self.res
        h, w = self.shape
        self.coarse_shape = (-(-h // self.k), -(-w // self.k))
        self.layers = {n: Canvas(self.shape, self.res) for n in LAYERS}
        self.hw_max = cfg.path_width[1] / 2
        self._groups = 0

    def count(self, per_ha: float, area_ha: float | None = None) -> int:
        """Random count with mean ``per_ha * area``, rounded stochastically."""
        return int(per_ha * (self.area_ha if area_ha is None else area_ha) + self.rng.random())

    def solo(self) -> int:
        """A fresh group id (< 0) for nodes that nothing joins yet (anchors use ids > 0)."""
        self._groups -= 1
        return self._groups

    def u(self, r: Range) -> float:
        return float(self.rng.uniform(r[0], r[1]))

    def random_point(self) -> np.ndarray:
        return self.rng.random(2) * self.size

    def grid(self, pts: np.ndarray, pad: float):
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

    def span(self, r: Road) -> tuple[float, float]:
        """Interval of u along r whose centre-line point lies inside the world [m]."""
        lo, hi = 0.0, r.length
        for k in (0, 1):
            if abs(r.d[k]) < 1e-9:
                continue
            a, b = sorted(((0.0 - r.p0[k]) / r.d[k], (self.size[k] - r.p0[k]) / r.d[k]))
            lo, hi = max(lo, a), min(hi, b)
        return lo, hi

    def cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coarse (row, col) of points (N, 2), clipped to the grid, and whether each point
        lies inside the world."""
        rc = np.floor(pts[:, ::-1] / self.cres).astype(int)
        ok = (pts >= 0).all(axis=1) & (pts < self.size).all(axis=1)
        h, w = self.coarse_shape
        return rc[:, 0].clip(0, h - 1), rc[:, 1].clip(0, w - 1), ok


@dataclass
class Placement:
    """The coarse grid (ceil(H/k), ceil(W/k)) bool of what has been placed: roads first, then
    buildings, plazas, halls, the pond and alleys claim room on it."""

    draft: Draft
    occ: np.ndarray

    def fits(self, rects: list[Rect], margin: float) -> bool:
        """Whether the rectangles grown by ``margin`` [m] miss everything placed; shapes may
        overhang the world's edge."""
        for step in (4.0, 1.0):  # a sparse look rejects most candidates cheaply
            for rect in rects:
                r, c, inside = self.draft.cells(rect.grown(margin).points(step))
                if self.occ[r[inside], c[inside]].any():
                    return False
        return True

    def occupy(self, rects: list[Rect], margin: float) -> None:
        """Mark the rectangles grown by ``margin`` [m] as taken on the placement grid."""
        for rect in rects:
            r, c, inside = self.draft.cells(rect.grown(margin).points(self.draft.cres / 2))
            self.occ[r[inside], c[inside]] = True


@dataclass
class Clearance:
    """The distance [m] (ceil(H/k), ceil(W/k)) on the coarse grid to anything a path must
    avoid (roads, curbs, crosswalks, buildings, water, the world's edge), with the road layer
    (H, W) uint8 codes for where a path may end."""

    draft: Draft
    dist: np.ndarray
    codes: np.ndarray

    def clear(self, p: np.ndarray, q: np.ndarray, hw: np.ndarray) -> np.ndarray:
        """Whether segments p[i]-q[i] (E, 2) keep ``hw[i]`` [m] clear of blocked cells; (E,)."""
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        d = self.draft
        n = int(np.linalg.norm(q - p, axis=1).max() / (d.cres / 2)) + 2
        t = np.linspace(0.0, 1.0, n)
        pts = p[:, None, :] + t[None, :, None] * (q - p)[:, None, :]
        r, c, inside = d.cells(pts.reshape(-1, 2))
        dist = np.where(inside, self.dist[r, c], 0.0).reshape(len(p), n)
        return (dist >= hw[:, None]).all(axis=1)

    def node_ok(self, xy: np.ndarray) -> bool:
        """Whether a path may end at ``xy``: inside the world, off road bands, with clearance."""
        d = self.draft
        r, c, inside = d.cells(xy[None])
        if not inside[0]:
            return False
        row, col = np.floor(xy[::-1] / d.res).astype(int)
        return self.codes[row, col] == 0 and self.dist[r[0], c[0]] >= d.hw_max
