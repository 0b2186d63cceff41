"""The path stages: the fixed layers drawn and the clearance grid derived from them, the lawn
paths (a spanning tree over path nodes with loops, dog-legs and dead ends) and the walled
dead-end alleys."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from mtgnav.world.campus.blocks import Buildings, Paved
from mtgnav.world.campus.draft import CURB, Clearance, Draft, Placement
from mtgnav.world.campus.shapes import Node, Rect, angle_gap, block_any, unit

# A walkway segment: start, end [m] and width [m].
Segment = tuple[np.ndarray, np.ndarray, float]


def clearance(
    dft: Draft,
    codes: np.ndarray,
    bld: Buildings,
    paved: list[Paved],
    pond_poly: np.ndarray | None,
) -> tuple[Clearance, np.ndarray, np.ndarray]:
    """Draw the fixed layers (aprons, buildings, plazas, planters, the pond); the distance [m]
    on the coarse grid to anything a path must avoid (roads, curbs, crosswalks, buildings, water
    and the world's edge), and the building and water masks (H, W)."""
    lay = dft.layers
    for rects, apron in bld.blocks:
        for rect in rects:
            lay["walk"].polygon(rect.grown(apron).polygon())
            lay["bld"].polygon(rect.polygon())
    for kind, shape in paved:
        if kind == "rect":
            lay["walk"].polygon(shape.polygon())
        else:
            lay["walk" if kind == "disc" else "planter"].disc(*shape)
    if pond_poly is not None:
        lay["water"].polygon(pond_poly)
    building = lay["bld"].mask()
    water = lay["water"].mask()
    blocked = block_any((codes >= CURB) | building | water, dft.k)
    free = np.pad(~blocked, 1, constant_values=False)
    dist = ndimage.distance_transform_edt(free)[1:-1, 1:-1] * dft.cres
    return Clearance(dft, dist, codes), building, water


def lawn_paths(
    dft: Draft, clear: Clearance, nodes: list[Node], bld: Buildings
) -> tuple[list[Segment], list[Segment]]:
    """A spanning tree of lawn paths over ``nodes`` (anchors, plazas, halls) and the building
    entrances and hubs added here, plus loops, dog-legs and dead ends: the segments laid and
    the dead ends among them."""
    cfg, rng = dft.cfg, dft.rng
    segments: list[Segment] = []
    spurs: list[Segment] = []
    nodes = list(nodes)
    for b, doors in enumerate(bld.entrances):
        for node, stub in doors:
            nodes.append(Node(node, bld.groups[b], (stub, dft.u(cfg.path_width)), False))
    for _ in range(dft.count(cfg.hub_density)):
        nodes.append(Node(dft.random_point(), dft.solo(), None, True))
    nodes = [nd for nd in nodes if clear.node_ok(nd.xy)]
    if len(nodes) < 2:
        return segments, spurs
    xy = np.stack([nd.xy for nd in nodes])
    group = np.array([nd.group for nd in nodes])
    hub = np.array([nd.hub for nd in nodes])
    i, j = np.triu_indices(len(nodes), 1)
    length = np.linalg.norm(xy[j] - xy[i], axis=1)
    cand = (length >= 2.0) & (length <= cfg.max_path_length) & (group[i] != group[j])
    i, j, length = i[cand], j[cand], length[cand]
    width = rng.uniform(*cfg.path_width, size=len(i))
    ok = clear.clear(xy[i], xy[j], width / 2)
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
            if angle_gap(heading[int(k)], x) >= math.radians(100):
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
        if all(angle_gap(heading.get(k, []), x) >= math.radians(35) for k, x in ang.items()):
            chosen.append(int(e))
            add(int(e))
    for e in chosen:
        segments += _lay(dft, clear, xy[i[e]], xy[j[e]], float(width[e]))
    for k in heading:
        if nodes[k].stub is not None:
            segments.append((nodes[k].stub[0], nodes[k].xy, nodes[k].stub[1]))
    spurs = _dead_ends(dft, clear, segments)
    return segments + spurs, spurs


def _lay(dft: Draft, clear: Clearance, a: np.ndarray, b: np.ndarray, width: float):
    """Path a-b as segments: sometimes two axis-aligned legs, when both legs are clear."""
    d = b - a
    if dft.rng.random() < dft.cfg.dogleg_prob and np.abs(d).min() >= 4.0:
        corner = np.array([b[0], a[1]]) if dft.rng.random() < 0.5 else np.array([a[0], b[1]])
        hw = np.full(2, width / 2)
        if clear.clear(np.stack([a, corner]), np.stack([corner, b]), hw).all():
            return [(a, corner, width), (corner, b, width)]
    return [(a, b, width)]


def _dead_ends(dft: Draft, clear: Clearance, segments: list[Segment]) -> list[Segment]:
    """Short spurs off existing paths that lead nowhere (a spur may branch off an earlier
    spur)."""
    rng = dft.rng
    if not segments:
        return []
    laid = list(segments)
    spurs: list[Segment] = []
    for _ in range(dft.count(dft.cfg.dead_end_density)):
        a, b, width = laid[int(rng.integers(len(laid)))]
        d = b - a
        if np.linalg.norm(d) < 1.0:
            continue
        base = a + rng.uniform(0.25, 0.75) * d
        ang = math.atan2(d[1], d[0]) + rng.choice([-1, 1]) * (math.pi / 2) + rng.uniform(-0.6, 0.6)
        end = base + unit(ang) * rng.uniform(4.0, 12.0)
        w = dft.u(dft.cfg.path_width)
        if clear.clear(base[None], end[None], np.array([w / 2]))[0]:
            laid.append((base, end, w))
            spurs.append((base, end, w))
    return spurs


def alleys(
    dft: Draft,
    place: Placement,
    clear: Clearance,
    bld: Buildings,
    segments: list[Segment],
) -> tuple[list[Segment], list[Segment]]:
    """Dead-end alleys: 2-4 m wide walled strips leading out from a building's apron, so
    that walking in, the alley runs into the building wall (walls drawn on the wall layer).
    Their walkway segments (from the apron) and dead ends (from the apron's rim)."""
    cfg, rng = dft.cfg, dft.rng
    walks: list[Segment] = []
    spurs: list[Segment] = []
    entrances = bld.entrances
    if not entrances:
        return walks, spurs
    target, placed = dft.count(cfg.alley_density), 0
    for _ in range(20 * target):
        if placed == target:
            break
        b = int(rng.integers(len(entrances)))
        node, foot = entrances[b][int(rng.integers(len(entrances[b])))]
        out = (node - foot) / np.linalg.norm(node - foot)
        w = rng.uniform(2.0, 4.0)
        length = rng.uniform(6.0, 16.0)
        for shrink in (1.0, 0.6, 0.35):  # shorter variants of an alley that does not fit
            end = node + out * length * shrink
            strip = Rect((node + end) / 2, (length * shrink, w), math.atan2(*out[::-1]))
            if (
                clear.clear(node[None], end[None], np.array([w / 2 + 0.3]))[0]
                and place.fits([strip], 0.5)
                and not _near_paths(segments + walks, node, end, w / 2 + 0.3)
            ):
                break
        else:
            continue
        place.occupy([strip], 0.5)
        placed += 1
        rim = foot + out * bld.blocks[b][1] / 2
        walks.append((foot, end, w))
        spurs.append((rim, end, w))
        side = np.array([-out[1], out[0]]) * (w / 2 - 0.15)
        for sgn in (-1.0, 1.0):
            dft.layers["wall"].segment(rim + sgn * side, end + sgn * side, 0.3, False)
    return walks, spurs


def _near_paths(segments: list[Segment], p: np.ndarray, q: np.ndarray, margin: float) -> bool:
    """Whether segment p-q comes within ``margin`` [m] of the band of any of ``segments``."""
    if not segments:
        return False
    n = int(np.linalg.norm(q - p) / 0.5) + 2
    pts = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)  # (n, 2)
    a = np.stack([s[0] for s in segments])  # (S, 2)
    d = np.stack([s[1] for s in segments]) - a
    hw = np.array([s[2] for s in segments]) / 2
    t = ((pts[:, None, :] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)
    foot = a + t.clip(0.0, 1.0)[..., None] * d  # (n, S, 2)
    gap = np.linalg.norm(pts[:, None, :] - foot, axis=-1) - hw
    return bool((gap < margin).any())
