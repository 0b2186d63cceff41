"""The stages that claim room on the lawn: buildings with aprons and entrances, plazas, walled
halls and the pond, each checked against and marked on the placement grid."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mtgnav.world.campus.draft import Draft, Placement
from mtgnav.world.campus.shapes import Node, Rect, block_any, footprint, turn

# A paved shape: ("rect", Rect), ("disc", (centre, radius)) or ("planter", (centre, radius)).
Paved = tuple[str, object]
Tree = tuple[np.ndarray, float]  # trunk position [m] and radius of its blocked area [m]


@dataclass
class Buildings:
    """Per building: its footprint rectangles and apron width [m], its entrances (path node,
    foot on the apron) and the group of its path nodes (already joined by its apron)."""

    blocks: list[tuple[list[Rect], float]]
    entrances: list[list[tuple[np.ndarray, np.ndarray]]]
    groups: list[int]


@dataclass
class Plazas:
    """Paved squares and discs (with planters), the rectangles street furniture goes on, the
    path node of each plaza and the planters' trees."""

    paved: list[Paved]
    rects: list[Rect]
    nodes: list[Node]
    trees: list[Tree]


def buildings(dft: Draft, codes: np.ndarray) -> tuple[Placement, Buildings]:
    """Rectangles and L shapes ringed by a sidewalk apron, with candidate entrances; the
    placement grid starts from the road layer (H, W) and holds them."""
    cfg, rng = dft.cfg, dft.rng
    place = Placement(dft, block_any(codes != 0, dft.k))
    out = Buildings([], [], [])
    blocks, entrances, groups = out.blocks, out.entrances, out.groups
    target = dft.count(cfg.building_density)
    lo, hi = cfg.building_size
    for _ in range(40 * target):
        if len(blocks) == target:
            break
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
        centre = dft.random_point()
        wing = rng.uniform(0.4, 0.9), rng.uniform(0.3, 0.5), *rng.choice([-1.0, 1.0], size=2)
        ell = rng.random() < cfg.l_shape_prob
        apron = dft.u(cfg.apron_width)
        gap = rng.uniform(2.0, 5.0)
        for shrink in (1.0, 0.8, 0.64):  # smaller variants of a shape that does not fit
            sa, sb = max(lo, a * shrink), max(lo, b * shrink)
            rects = footprint(centre, sa, sb, angle, wing if ell else None, hi)
            if place.fits(rects, apron + gap):
                break
        else:
            continue
        place.occupy(rects, apron)
        blocks.append((rects, apron))
        groups.append(dft.solo())
        doors = []
        for rect in rects:
            c, s = math.cos(rect.angle), math.sin(rect.angle)
            ax, ay = np.array([c, s]), np.array([-s, c])  # the rectangle's own axes
            lx, ly = rect.size
            for way, half, along, side_len in (
                (ax, lx / 2, ay, ly),
                (-ax, lx / 2, ay, ly),
                (ay, ly / 2, ax, lx),
                (-ay, ly / 2, ax, lx),
            ):
                foot = rect.centre + way * half + along * rng.uniform(-0.3, 0.3) * side_len
                doors.append((foot + way * (apron + dft.hw_max + 0.5), foot + way * apron / 2))
        entrances.append(doors)
    return place, out


def plazas(dft: Draft, place: Placement, bld: Buildings) -> Plazas:
    """Paved squares in front of buildings or free on the lawn; round ones get a planter."""
    cfg, rng = dft.cfg, dft.rng
    out = Plazas([], [], [], [])
    blocks, entrances = bld.blocks, bld.entrances
    target = dft.count(cfg.plaza_density)
    placed = 0
    for _ in range(40 * target):
        if placed == target:
            break
        depth, width = dft.u(cfg.plaza_size), dft.u(cfg.plaza_size)
        if blocks and rng.random() < 0.5:
            b = int(rng.integers(len(blocks)))
            node, foot = entrances[b][int(rng.integers(len(entrances[b])))]
            way = (node - foot) / np.linalg.norm(node - foot)
            rim = foot + way * blocks[b][1] / 2  # the apron's outer edge
            angle = math.atan2(way[1], way[0])
            draw = Rect(rim + way * (depth / 2 - 0.5), (depth + 1.0, width), angle)
            check = Rect(rim + way * (depth / 2 + 1.0), (max(depth - 2.0, 0.5), width), angle)
            if not place.fits([check], 0.5):
                continue
            group = bld.groups[b]
            out.paved.append(("rect", draw))
            out.rects.append(Rect(check.centre, check.size, angle))
            out.nodes.append(Node(rim + way * depth / 2, group, None, False))
        else:
            centre = dft.random_point()
            angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
            draw = Rect(centre, (depth, width), angle)
            if not place.fits([draw], 1.0):
                continue
            group = dft.solo()
            if rng.random() < 0.4:
                radius = min(depth, width) / 2
                out.paved.append(("disc", (centre, radius)))
                if rng.random() < 0.6:
                    pr = rng.uniform(0.12, 0.22) * 2 * radius
                    out.paved.append(("planter", (centre, pr)))
                    out.trees.append((centre, min(dft.u(cfg.tree_radius), pr - 0.2)))
            else:
                out.paved.append(("rect", draw))
                out.rects.append(draw)
            out.nodes.append(Node(centre, group, None, False))
        place.occupy([draw], 0.5)
        placed += 1
    return out


def halls(dft: Draft, place: Placement) -> tuple[list[Paved], list[Node]]:
    """Wide indoor-like halls: a paved 15-30 m rectangle walled 0.3 m thick with 2-3
    doorways (lawn paths that cross a wall open it too) and a grid of columns inside, drawn on
    the wall and obstacle layers; their paved rectangles and path nodes."""
    cfg, rng = dft.cfg, dft.rng
    paved: list[Paved] = []
    nodes: list[Node] = []
    target = dft.count(cfg.hall_density)
    placed = 0
    for _ in range(40 * target):
        if placed == target:
            break
        angle = math.radians(rng.uniform(-1, 1) * cfg.road_angle_jitter_deg)
        rect = Rect(dft.random_point(), tuple(rng.uniform(15.0, 30.0, 2)), angle)
        if not place.fits([rect], 1.5):
            continue
        placed += 1
        place.occupy([rect], 1.0)
        paved.append(("rect", rect))
        nodes.append(Node(rect.centre, dft.solo(), None, False))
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
                dft.layers["wall"].segment(p0, p0 + d * s0 / n, 0.3, False)
                dft.layers["wall"].segment(p0 + d * (s0 + w) / n, p1, 0.3, False)
            else:
                dft.layers["wall"].segment(p0, p1, 0.3, False)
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
                dft.layers["obst"].disc(rect.centre + la * ax + lb * ay, rad)
    return paved, nodes


def pond(dft: Draft, place: Placement) -> np.ndarray | None:
    """At most one elliptical pond on open lawn: its outline (48, 2) [m], or None."""
    cfg, rng = dft.cfg, dft.rng
    if rng.random() >= cfg.pond_prob:
        return None
    for _ in range(60):
        a, b = dft.u(cfg.pond_size) / 2, dft.u(cfg.pond_size) / 2
        angle = rng.uniform(0, math.pi)
        box = Rect(dft.random_point(), (2 * a, 2 * b), angle)
        if not place.fits([box], 3.0):
            continue
        t = np.linspace(0, 2 * math.pi, 48, endpoint=False)
        wobble = 1.0 + 0.08 * np.sin(3 * t + rng.uniform(0, 2 * math.pi))
        local = np.stack([a * np.cos(t), b * np.sin(t)], axis=-1) * wobble[:, None]
        c, s = math.cos(angle), math.sin(angle)
        place.occupy([box], 1.0)
        return box.centre + turn(local, c, s)
    return None
