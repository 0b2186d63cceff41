"""The road stages: roads laid across the world, the road layer (road, curb, verge, sidewalk
bands), crosswalks with ramps, and the path anchors beside roadside sidewalks."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
from scipy import ndimage

from mtgnav.world.campus.draft import CURB, ROAD, VERGE, WALK, XWALK, Draft
from mtgnav.world.campus.shapes import Node, Road, block_any, unit

# A junction: (road i, road j, u on i, u on j, |sin| of the angle between them).
Junction = tuple[int, int, float, float, float]


def layout_roads(dft: Draft) -> tuple[list[Road], list[Junction]]:
    """East-west roads spanning the world, and north-south ones of which all but the first
    may end at a T-junction; with every pair of roads that cross."""
    cfg, rng = dft.cfg, dft.rng
    reach = float(np.hypot(*dft.size))
    roads: list[Road] = []
    for axis in (0, 1):  # 0: east-west roads spread along y, 1: north-south spread along x
        span = dft.size[1 - axis]
        n = max(1, round(span / cfg.road_spacing + rng.uniform(-0.5, 0.5)))
        for i in range(n):
            offset = span * (i + 0.5 + rng.uniform(-0.2, 0.2)) / n
            along = dft.size[axis] * rng.uniform(0.4, 0.6)
            centre = np.array([along, offset] if axis == 0 else [offset, along])
            jitter = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
            d = unit(axis * math.pi / 2 + jitter)
            sides = rng.random(2) < cfg.verge_prob
            road = Road(
                p0=centre - reach * d,
                d=d,
                length=2 * reach,
                width=dft.u(cfg.road_width),
                curb=dft.u(cfg.curb_width),
                verge=np.where(sides, rng.uniform(*cfg.verge_width, size=2), 0.0),
                walk=rng.uniform(*cfg.sidewalk_width, size=2),
            )
            # The first north-south road crosses every east-west one, keeping roads joined.
            if axis == 1 and i > 0 and rng.random() < cfg.t_junction_prob:
                _end_at_first_crossing(rng, roads, road)
            roads.append(road)
    junctions = [
        (i, j, *h) for i, j in combinations(range(len(roads)), 2) if (h := _hit(roads[i], roads[j]))
    ]
    return roads, junctions


def _end_at_first_crossing(rng: np.random.Generator, roads: list[Road], road: Road) -> None:
    """Cut ``road`` to run from one world edge to the first of ``roads`` it meets (a
    T-junction)."""
    hits = [h[0] for h in (_hit(road, r) for r in roads) if h]
    if not hits:
        return
    if rng.random() < 0.5:
        road.length = min(hits)
    else:
        road.p0 = road.at(max(hits), 0.0)
        road.length -= max(hits)


def _hit(a: Road, b: Road) -> tuple[float, float, float] | None:
    """Where the centre lines of a and b cross: (u on a, u on b, |sin angle|), or None."""
    det = a.d[0] * -b.d[1] + b.d[0] * a.d[1]
    if abs(det) < 1e-6:
        return None
    s, t = np.linalg.solve(np.stack([a.d, -b.d], axis=1), b.p0 - a.p0)
    eps = 1e-6
    if -eps <= s <= a.length + eps and -eps <= t <= b.length + eps:
        return float(s), float(t), abs(det)
    return None


def _frame(r: Road, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dx, dy = x - r.p0[0], y - r.p0[1]
    return dx * r.d[0] + dy * r.d[1], dy * r.d[0] - dx * r.d[1]


def road_layer(dft: Draft, roads: list[Road]) -> np.ndarray:
    """(H, W) uint8 code of the road band every cell lies in: road, curb, verge, sidewalk or
    none (0)."""
    codes = np.zeros(dft.shape, dtype=np.uint8)
    for r in roads:
        ends = np.stack([r.p0, r.at(r.length, 0.0)])
        g = dft.grid(ends, max(r.outer(0), r.outer(1)))
        if g is None:
            continue
        sl, x, y = g
        u, v = _frame(r, x, y)
        e = np.abs(v) - r.width / 2
        left = v >= 0
        verge = np.where(left, r.verge[0], r.verge[1])
        walk = np.where(left, r.walk[0], r.walk[1])
        code = np.select(
            [e < 0, e < r.curb, e < r.curb + verge, e < r.curb + verge + walk],
            [ROAD, CURB, VERGE, WALK],
            0,
        ).astype(np.uint8)
        code[(u < 0) | (u > r.length)] = 0
        np.maximum(codes[sl], code, out=codes[sl])
    return codes


def _crosswalk(dft: Draft, codes: np.ndarray, r: Road, uc: float, width: float) -> None:
    """A crosswalk across r at ``uc`` painted into ``codes``: its curb cells become the ramp,
    its verge a sidewalk."""
    vmax = r.width / 2 + r.curb + r.verge.max()
    corners = r.at(uc + np.array([-1, 1, 1, -1]) * width / 2, np.array([-1, -1, 1, 1]) * vmax)
    g = dft.grid(corners, dft.res)
    if g is None:
        return
    sl, x, y = g
    u, v = _frame(r, x, y)
    e = np.abs(v) - r.width / 2
    strip = (np.abs(u - uc) <= width / 2) & (e < r.curb + np.where(v >= 0, *r.verge))
    sub = codes[sl]
    sub[strip & (sub >= CURB)] = XWALK
    sub[strip & (sub == VERGE)] = WALK


def crosswalks(
    dft: Draft, roads: list[Road], junctions: list[Junction], codes: np.ndarray
) -> tuple[np.ndarray, list[list[float]]]:
    """The road layer with crosswalks on every arm at junctions and mid-block, and per road the
    positions u [m] along it where lawn paths may lead (mid-block crosswalks among them)."""
    cfg, rng = dft.cfg, dft.rng
    codes = codes.copy()
    cuts: list[list[float]] = [[] for _ in roads]
    for i, j, ui, uj, sin in junctions:
        cuts[i].append(ui)
        cuts[j].append(uj)
        for a, b, ua in ((i, j, ui), (j, i, uj)):
            ra, rb = roads[a], roads[b]
            cot = math.sqrt(max(1.0 - sin * sin, 0.0)) / sin
            width = dft.u(cfg.crosswalk_width)
            near = (rb.width / 2 + rb.curb + 1.0) / sin + ra.width / 2 * cot
            for sgn in (-1.0, 1.0):
                uc = ua + sgn * (near + width / 2)
                lo, hi = dft.span(ra)
                if ra.length >= uc + width / 2 and uc - width / 2 >= 0 and lo <= uc <= hi:
                    _crosswalk(dft, codes, ra, uc, width)
    anchor_u: list[list[float]] = []
    for r, cut in zip(roads, cuts, strict=True):
        lo, hi = dft.span(r)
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
            _crosswalk(dft, codes, r, uc, dft.u(cfg.crosswalk_width))
            mid.append(uc)
        for a, b in free:
            n = int((b - a) / cfg.crosswalk_spacing + rng.random())
            for k in range(n):
                uc = a + (b - a) * (k + 0.5 + rng.uniform(-0.2, 0.2)) / n
                _crosswalk(dft, codes, r, uc, dft.u(cfg.crosswalk_width))
                mid.append(uc)
        u = lo + rng.uniform(0, 20)
        while u < hi:
            mid.append(u)
            u += rng.uniform(25, 45)
        anchor_u.append(mid)
    return codes, anchor_u


def anchors(
    dft: Draft, roads: list[Road], anchor_u: list[list[float]], codes: np.ndarray
) -> list[Node]:
    """Path nodes on the lawn beside roadside sidewalks, with stubs into the sidewalk.

    An anchor's group is the connected piece of roadside sidewalk (crosswalks aside) that
    its stub reaches: that sidewalk already joins the anchors of one block.
    """
    nodes: list[Node] = []
    label, _ = ndimage.label(block_any(codes == WALK, dft.k))
    for r, us in zip(roads, anchor_u, strict=True):
        for u in us:
            for side, sgn in ((0, 1.0), (1, -1.0)):
                outer = r.outer(side)
                node = r.at(u, sgn * (outer + dft.hw_max + 0.5))
                start = r.at(u, sgn * (outer - r.walk[side] / 2))
                row, col = np.floor(start[::-1] / dft.cres).astype(int)
                inside = 0 <= row < label.shape[0] and 0 <= col < label.shape[1]
                if not inside or label[row, col] == 0:
                    continue
                stub = (start, dft.u(dft.cfg.path_width))
                nodes.append(Node(node, int(label[row, col]), stub, False))
    return nodes
