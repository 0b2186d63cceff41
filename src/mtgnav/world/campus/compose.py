"""The last stages: the layers composed into classes (vegetation drawn on the way, only ever
over grass) and the near obstacles painted over the sidewalks."""

from __future__ import annotations

import math

import numpy as np

from mtgnav.world.campus.blocks import Buildings, Tree
from mtgnav.world.campus.draft import CURB, ROAD, WALK, XWALK, Draft
from mtgnav.world.campus.paths import Segment
from mtgnav.world.campus.shapes import Rect, Road, rectangle_polygon
from mtgnav.world.classes import Cls


def compose(
    dft: Draft,
    codes: np.ndarray,
    building: np.ndarray,
    water: np.ndarray,
    segments: list[Segment],
    roads: list[Road],
    bld: Buildings,
    planted: list[Tree],
) -> np.ndarray:
    """Paint the layers into classes (H, W) uint8; vegetation only ever replaces grass."""
    walk = dft.layers["walk"]
    for a, b, w in segments:
        walk.segment(a, b, w)
    cls = np.full(dft.shape, int(Cls.GRASS), dtype=np.uint8)
    cls[water] = Cls.WATER
    cls[walk.mask()] = Cls.SIDEWALK
    cls[dft.layers["planter"].mask()] = Cls.GRASS
    for code, c in ((WALK, Cls.SIDEWALK), (CURB, Cls.CURB), (ROAD, Cls.ROAD)):
        cls[codes == code] = c
    cls[codes == XWALK] = Cls.CROSSWALK
    cls[building] = Cls.BUILDING
    _vegetation(dft, cls, roads, segments, bld, planted)
    grass = cls == Cls.GRASS
    cls[dft.layers["bush"].mask() & grass] = Cls.BUSH
    cls[dft.layers["tree"].mask() & grass] = Cls.TREE
    return cls


def street_furniture(
    dft: Draft,
    cls: np.ndarray,
    roads: list[Road],
    plazas: list[Rect],
    lawn: list[Segment],
    spurs: list[Segment],
) -> np.ndarray:
    """``cls`` (H, W) with near obstacles painted over sidewalk cells only: bollards, benches,
    parked cars and bikes, fences across dead ends, construction barriers and the walls and
    columns of halls and alleys (walls open where a lawn path crosses them)."""
    cfg, rng = dft.cfg, dft.rng
    obst = dft.layers["obst"]

    def frame(rect: Rect):
        c, s = math.cos(rect.angle), math.sin(rect.angle)
        ax, ay = np.array([c, s]), np.array([-s, c])
        return lambda la, lb: rect.centre + la * ax + lb * ay

    for _ in range(dft.count(cfg.bollard_row_density)):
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
        elif roads:  # along the road side of a roadside sidewalk
            r = roads[int(rng.integers(len(roads)))]
            side = int(rng.integers(2))
            lo, hi = dft.span(r)
            u0 = rng.uniform(lo, hi)
            v = (r.width / 2 + r.curb + r.verge[side] + 0.35) * (1.0 if side == 0 else -1.0)
            for k in range(int(rng.integers(4, 11))):
                obst.disc(r.at(u0 + k * step, v), rad)

    for _ in range(dft.count(cfg.bench_density)):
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
            la0 = rng.uniform(-rect.size[0] / 2 + 1.5, rect.size[0] / 2 - 1.5 - 2.6 * max(n - 1, 0))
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

    for a, b, w in spurs:  # a fence or wall across the end of a dead end, or partway
        if rng.random() >= cfg.fence_prob:
            continue
        d = b - a
        n = float(np.linalg.norm(d))
        t = 1.0 if rng.random() < 0.5 else rng.uniform(0.5, 0.9)
        p = a + d * max(t - 0.4 / n, 0.0)
        nrm = np.array([-d[1], d[0]]) / n
        obst.segment(p - nrm * (w / 2 + 0.3), p + nrm * (w / 2 + 0.3), rng.uniform(0.1, 0.3), False)

    for _ in range(dft.count(cfg.barrier_density)):
        closed = False  # only a dead end may be closed off completely
        if spurs and rng.random() < 0.25:
            a, b, w = spurs[int(rng.integers(len(spurs)))]
            closed = rng.random() < 0.5
        elif lawn and rng.random() < 0.7:
            a, b, w = lawn[int(rng.integers(len(lawn)))]
        elif roads:
            r = roads[int(rng.integers(len(roads)))]
            side = int(rng.integers(2))
            lo, hi = dft.span(r)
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

    door = dft.layers["door"]
    for a, b, w in lawn:
        door.segment(a, b, w)
    solid = obst.mask() | (dft.layers["wall"].mask() & ~door.mask())
    cls = cls.copy()
    cls[solid & (cls == Cls.SIDEWALK)] = Cls.OBSTACLE
    return cls


def _vegetation(
    dft: Draft,
    cls: np.ndarray,
    roads: list[Road],
    segments: list[Segment],
    bld: Buildings,
    planted: list[Tree],
) -> None:
    """Draw trees (``planted`` ones, in planters, first) and bushes on their layers; ``cls``
    (H, W) says where the lawn is."""
    trees = planted + _road_trees(dft, roads) + _path_greenery(dft, segments)
    _building_hedges(dft, bld)
    trees += _lawn_greenery(dft, cls)
    for p, rad in trees:
        dft.layers["tree"].disc(p, rad)


def _road_trees(dft: Draft, roads: list[Road]) -> list[Tree]:
    """Rows of trees in the verges, or on the lawn just behind the roadside sidewalk."""
    trees: list[Tree] = []
    cfg, rng = dft.cfg, dft.rng
    for r in roads:
        lo, hi = dft.span(r)
        for side, sgn in ((0, 1.0), (1, -1.0)):
            u = lo + rng.uniform(0, 10)
            while u < hi:
                rad = dft.u(cfg.tree_radius)
                if r.verge[side] > 0:
                    rad = min(rad, r.verge[side] / 2)
                    v = r.width / 2 + r.curb + r.verge[side] / 2
                    trees.append((r.at(u, sgn * v), rad))
                elif rng.random() < 0.5:
                    v = r.outer(side) + rad + rng.uniform(0.1, 1.0)
                    trees.append((r.at(u, sgn * v), rad))
                u += rng.uniform(7, 14)
    return trees


def _path_greenery(dft: Draft, segments: list[Segment]) -> list[Tree]:
    """Trees right beside lawn paths (they hide what lies beyond) and hedges along them (on
    the bush layer)."""
    trees: list[Tree] = []
    cfg, rng = dft.cfg, dft.rng
    for a, b, w in segments:
        d = b - a
        n = float(np.linalg.norm(d))
        if n < 1.0:
            continue
        d, nrm = d / n, np.array([-d[1], d[0]]) / n
        s = rng.uniform(2, 8)
        while s < n:
            if rng.random() < cfg.path_tree_prob:
                rad = dft.u(cfg.tree_radius)
                off = w / 2 + rad + rng.uniform(0.05, 0.8)
                trees.append((a + s * d + rng.choice([-1, 1]) * off * nrm, rad))
            s += rng.uniform(6, 14)
        if rng.random() < cfg.hedge_prob:
            th = rng.uniform(0.6, 1.2)
            off = rng.choice([-1, 1]) * (w / 2 + rng.uniform(0.2, 0.6) + th / 2) * nrm
            t0 = rng.uniform(0.0, 0.4)
            t1 = min(t0 + rng.uniform(0.3, 0.6), 1.0)
            dft.layers["bush"].segment(a + t0 * n * d + off, a + t1 * n * d + off, th, False)
    return trees


def _building_hedges(dft: Draft, bld: Buildings) -> None:
    """Hedges along some building sides, just outside the apron (on the bush layer)."""
    cfg, rng = dft.cfg, dft.rng
    for rects, apron in bld.blocks:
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
                dft.layers["bush"].segment(p0, p1, th, False)


def _lawn_greenery(dft: Draft, cls: np.ndarray) -> list[Tree]:
    """Lawn trees, half of them in groves, and bush patches of a few overlapping discs (on
    the bush layer)."""
    trees: list[Tree] = []
    cfg, rng = dft.cfg, dft.rng
    grass = np.flatnonzero(cls == Cls.GRASS)
    if len(grass) == 0:
        return trees
    lawn_ha = len(grass) * dft.res**2 / 1e4

    def lawn_points(n: int) -> np.ndarray:
        idx = grass[rng.integers(len(grass), size=n)]
        rc = np.stack(np.unravel_index(idx, dft.shape), axis=-1) + rng.random((n, 2))
        return rc[:, ::-1] * dft.res

    n_trees = dft.count(cfg.tree_density, lawn_ha)
    groves = lawn_points(max(1, n_trees // 8))
    members = groves[rng.integers(len(groves), size=n_trees // 2)]
    members = members + rng.normal(0.0, 5.0, size=members.shape)
    for p in np.concatenate([lawn_points(n_trees - n_trees // 2), members]):
        trees.append((p, dft.u(cfg.tree_radius)))
    for p in lawn_points(dft.count(cfg.bush_density, lawn_ha)):
        for _ in range(int(rng.integers(1, 4))):
            dft.layers["bush"].disc(p + rng.uniform(-1.0, 1.0, size=2), rng.uniform(0.4, 1.3))
    return trees
